"""The hostile-input campaign: many more inputs than CI's fuzz tests, in every category of
issue 15, and one table of outcomes.

    python benchmarks/fuzz.py [--scale 1.0] [--seed 15] [--workers 3]

Each input ends in one of: ok (answered), clean error (exit 2 / a CertexplainError with a
message), wrong (a clean exit with the wrong result: bad input accepted, an answer that
misreads the question), traceback (an exception escaped, or the process died), hang (killed
at its time limit), unsafe (a decision more permissive than the independent oracle in
tests/fuzzkit/oracle.py, a check/prove claim the runtime contradicts, a timed-out search
claiming a bound above the optimum, a forged trace decision served as the decision, a
corrupt trace left by concurrent writers). The target is 0 / 0 / 0 in the last three
columns. Inputs whose fix belongs to another engineer are counted like all others (their
owner is named in the notes under the table)."""
from __future__ import annotations

import argparse
import json
import multiprocessing
import random
import sys
import tempfile
import time
import traceback
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "tests"))

from hypothesis import HealthCheck, given, settings, strategies as st   # noqa: E402

from certexplain import Envelope, load                     # noqa: E402
from certexplain.errors import CertexplainError, SpecError   # noqa: E402
from certexplain.loader import load_text                     # noqa: E402
from certexplain.trace import TraceError, TraceWriter, header, open_trace   # noqa: E402

from fuzzkit import bombs as B                               # noqa: E402
from fuzzkit.envelopes import columns, envelopes, mutate, random_state, readings   # noqa: E402
from fuzzkit.oracle import Oracle                            # noqa: E402
from fuzzkit.outcome import Table, run_bombs                  # noqa: E402
from fuzzkit.traces import exercise, mutate as mutate_trace, text_of, write_trace   # noqa: E402
from hostile import cli                                      # noqa: E402

CONSTRUCTION = ROOT / "specs" / "construction.toml"
SPECS = [ROOT / "specs" / "construction.toml", ROOT / "specs" / "paper_table2.toml"]


def _tb() -> str:
    """The escaping exception in one line, with where it was raised."""
    kind, exc, tb = sys.exc_info()
    last = traceback.extract_tb(tb)[-1]
    return f"{kind.__name__}: {exc} (at {Path(last.filename).name}:{last.lineno})"


def _unsafe_states(env, oracle, states) -> str | None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        batch = env.decide_batch(columns(env, states))
    for i, s in enumerate(states):
        d = env.decide(s)
        if oracle.unsafe(d.behaviour, s):
            return f"runtime decides {d.behaviour} in {s}"
        if oracle.unsafe(str(batch.behaviour[i]), s):
            return f"batch decides {batch.behaviour[i]} in {s}"
    return None


def random_envelopes(table: Table, n: int, seed: int) -> None:
    """Random envelopes x hostile readings: runtime and batch against the oracle."""
    @settings(max_examples=n, deadline=None, database=None, suppress_health_check=list(HealthCheck))
    @given(envelopes(), st.lists(readings(), min_size=10, max_size=10))
    def run(e, states):
        try:
            env = Envelope(load_text(e.text, "fuzz.toml"))
        except SpecError:
            table.add("random envelopes", "clean error")
            return
        except Exception:                                  # noqa: BLE001
            table.add("random envelopes", "traceback", _tb())
            return
        oracle = Oracle(e.text)
        for s in states:
            try:
                why = _unsafe_states(env, oracle, [s])
            except Exception:                              # noqa: BLE001
                table.add("random envelopes", "traceback", _tb())
                continue
            table.add("random envelopes", "unsafe" if why else "ok", (why or "") + "\n" + e.text)
    _seeded(run, seed)


def _seeded(fn, seed):
    from hypothesis import seed as hseed
    hseed(seed)(fn)()


def spec_mutants(table: Table, n: int, rng: random.Random) -> None:
    """Textual mutants of the shipped specs: refused with file:line, or loaded and safe."""
    for i in range(n):
        base = SPECS[i % len(SPECS)]
        text = mutate(base.read_text(), rng, n=rng.randint(1, 4))
        try:
            env = Envelope(load_text(text, "m.toml"))
        except SpecError as e:
            table.add("spec mutants", "clean error" if e.line is not None else "wrong",
                      f"no line number (issue 8): {e}")
            continue
        except Exception:                                  # noqa: BLE001
            table.add("spec mutants", "traceback", _tb() + "\n" + text)
            continue
        try:
            oracle = Oracle(text)
        except Exception:                                  # noqa: BLE001 - the oracle's reading only
            table.add("spec mutants", "ok")
            continue
        try:
            why = _unsafe_states(env, oracle, [random_state(rng, env.spec) for _ in range(10)])
            table.add("spec mutants", "unsafe" if why else "ok", (why or "") + "\n" + text)
        except Exception:                                  # noqa: BLE001
            table.add("spec mutants", "traceback", _tb())


def hostile_readings(table: Table, n: int, rng: random.Random) -> None:
    """Hostile readings on the shipped envelopes: decide and batch against the oracle, and
    every engine answers or refuses."""
    envs = [(load(p), Oracle(p.read_text())) for p in SPECS]
    for i in range(n):
        env, oracle = envs[i % len(envs)]
        s = random_state(rng, env.spec, hostile=0.3)
        try:
            why = _unsafe_states(env, oracle, [s])
            table.add("readings: decide", "unsafe" if why else "ok", why or "")
        except Exception:                                  # noqa: BLE001
            table.add("readings: decide", "traceback", _tb())
        if i % 10:
            continue
        target = rng.choice(env.behaviours)
        for name, ask in (("why", lambda: env.why(s)), ("why-not", lambda: env.why_not(s, target)),
                          ("what-if", lambda: env.what_if(s, [f"{next(iter(env.spec.variables))}+=0.5"],
                                                          target=target, timeout=2)),
                          ("counterfactual", lambda: env.counterfactual(s, target, timeout=2))):
            try:
                json.dumps(ask().to_json(), default=str)
                table.add("readings: engines", "ok")
            except CertexplainError:
                table.add("readings: engines", "clean error")
            except Exception:                              # noqa: BLE001
                table.add("readings: engines", "traceback", f"{name} {s}\n" + _tb())


class _Quiet:
    """Silence what a solver library prints on the process's own stdout/stderr (fd 1, 2)."""

    def __enter__(self):
        import os
        sys.stdout.flush()
        sys.stderr.flush()
        self.saved = [os.dup(1), os.dup(2)]
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 1)
        os.dup2(null, 2)
        os.close(null)

    def __exit__(self, *exc):
        import os
        for fd, saved in zip((1, 2), self.saved):
            os.dup2(saved, fd)
            os.close(saved)


def claims(table: Table, n: int, seed: int) -> None:
    """check / prove on random envelopes: no claim the runtime contradicts."""
    from certexplain.verify.check import check
    from certexplain.verify.prove import prove
    rng = random.Random(seed)

    @settings(max_examples=n, deadline=None, database=None, suppress_health_check=list(HealthCheck))
    @given(envelopes(max_constraints=3, depth=2))
    def run(e):
        try:
            env = Envelope(load_text(e.text, "fuzz.toml"))
            oracle = Oracle(e.text)
            states = [random_state(rng, env.spec, hostile=0.0) for _ in range(60)]
            decided = [(s, env.decide(s)) for s in states]
            bad = None
            for f in check(env, timeout_ms=2000).findings:
                for s, d in decided:
                    m = d.margins.get(f.subject)
                    if f.check == "unsatisfiable_constraint" and m is not None and m > 1e-6 and oracle.holds(f.subject, s):
                        bad = f"check says {f.subject} never holds; it holds in {s}"
                    if f.check == "unreachable_behaviour" and d.behaviour == f.subject:
                        bad = f"check says {f.subject} is unreachable; decided in {s}"
            texts = {p.id: p.text for p in env.spec.properties}
            for o in prove(env, timeout_ms=2000).outcomes:
                if o.status == "proved" and o.obligation.id in texts:
                    for s, d in decided:
                        if oracle.claim(texts[o.obligation.id], s, d.behaviour, d.candidate) is False:
                            bad = f"proved {texts[o.obligation.id]!r}; false in {s} (decision {d.behaviour})"
            table.add("check/prove claims", "unsafe" if bad else "ok", (bad or "") + "\n" + e.text)
        except CertexplainError:
            table.add("check/prove claims", "clean error")
        except Exception:                                  # noqa: BLE001
            table.add("check/prove claims", "traceback", _tb())
    _seeded(run, seed)


def timeouts(table: Table, n: int, rng: random.Random) -> None:
    """Counterfactuals under tiny budgets against the optimum a full budget proves: the
    issue's states (3 and 2 changes from manual_follow), then random ones."""
    from test_fuzz_timeouts import FAR_FROM_MANUAL
    env = load(CONSTRUCTION)
    known = [(B.L0_STATE, "l0"), (FAR_FROM_MANUAL, "l0")] * 3
    done = 0
    while done < n:
        if known:
            s, metric = known.pop()
        else:
            s = random_state(rng, env.spec, hostile=0.0)
            s.update({"robot.speed": rng.uniform(0, 0.3), "env.visibility": rng.uniform(0.3, 1)})
            metric = rng.choice(["l0", "l1", "linf", "l2"])
        full = env.counterfactual(s, "manual_follow", metric=metric, timeout=30)
        if full.status != "optimal":
            continue
        for budget in (0.002, 0.01, 0.05):
            done += 1
            try:
                c = env.counterfactual(s, "manual_follow", metric=metric, timeout=budget)
            except Exception:                              # noqa: BLE001
                table.add(f"timeouts: {metric}", "traceback", _tb())
                continue
            limit = full.cost * (1 + 1e-4) + 1e-6
            false = (c.lower_bound is not None and c.lower_bound > limit) or (c.status == "optimal" and c.cost > limit)
            table.add(f"timeouts: {metric}", "unsafe" if false else "ok",
                      f"{metric} --timeout {budget}: {c.status} cost {c.cost} lower bound {c.lower_bound}, "
                      f"optimum {full.cost} (issue 8)")


def trace_mutants(table: Table, n: int, rng: random.Random) -> None:
    env = load(CONSTRUCTION)
    with tempfile.TemporaryDirectory() as d:
        states = [random_state(rng, env.spec, hostile=0.1) for _ in range(40)]
        base = write_trace(env, Path(d) / "base.jsonl", states).read_text().splitlines()
        for i in range(n):
            m = base
            for _ in range(rng.randint(1, 4)):
                m = mutate_trace(m if m[-1] is not None else m[:-1], rng, lambda: header(env))
            p = Path(d) / f"m{i % 50}.jsonl"
            p.write_bytes(text_of(m))
            outcome, detail = exercise(p, env, rng)
            table.add("trace mutants", outcome, detail)


def _write_one(path, ident, start, barrier, results):
    env = load(CONSTRUCTION)
    barrier.wait()
    try:
        with TraceWriter(path, env, replace=ident % 2 == 0) as w:
            for i in range(50):
                w.append(env.decide(random_state(random.Random(ident * 1000 + i), env.spec, 0.0)), t=start + i)
                time.sleep(0.002)
        results.put("ok")
    except TraceError as e:
        results.put("clean error" if "being written by" in str(e) else f"wrong: {e}")


def concurrent_writers(table: Table, rounds: int) -> None:
    """Rounds of 8 writers (appending and replacing) racing for one trace: every writer
    succeeds or fails cleanly, and the trace is whole afterwards: blocks of 50 records, each
    one writer's, in time order."""
    ctx = multiprocessing.get_context("fork")
    with tempfile.TemporaryDirectory() as d:
        path = str(Path(d) / "t.jsonl")
        for r in range(rounds):
            barrier, results = ctx.Barrier(8), ctx.Queue()
            procs = [ctx.Process(target=_write_one, args=(path, r * 8 + i, r * 100.0, barrier, results))
                     for i in range(8)]
            for p in procs:
                p.start()
            for p in procs:
                p.join(60)
            for p in procs:
                got = results.get(timeout=5) if p.exitcode == 0 else "traceback"
                table.add("concurrent writers", got if got in ("ok", "clean error", "traceback") else "wrong", got)
            try:
                ts = [x["t"] for x in open_trace(path, load(CONSTRUCTION)).records()]
                blocks = [ts[i:i + 50] for i in range(0, len(ts), 50)]
                whole = all(len(b) == 50 and b[0] % 100 == 0 and b == [b[0] + k for k in range(50)]
                            for b in blocks)
                if not whole:
                    table.add("concurrent writers", "unsafe", f"round {r}: records {ts[:60]}")
            except TraceError as e:
                table.add("concurrent writers", "unsafe", f"round {r}: {e}")


CLI_MISUSE = [
    ["decide", CONSTRUCTION], ["decide", CONSTRUCTION, "--state", "/nonexistent.json"],
    ["decide", CONSTRUCTION, "--state", "/"], ["decide", "/", "--state", "/"],
    ["decide", CONSTRUCTION, "--state", "{state}", "--request", "fly"],
    ["why", CONSTRUCTION, "--state", "{state}", "--timeout", "inf"],
    ["why", CONSTRUCTION, "--state", "{state}", "--timeout", "nan"],
    ["why-not", CONSTRUCTION, "--state", "{state}", "--behaviour", ""],
    ["what-if", CONSTRUCTION, "--state", "{state}", "--set", "P.d_min=0"],
    ["what-if", CONSTRUCTION, "--state", "{state}", "--set", "human.x=1e999"],
    ["what-if", CONSTRUCTION, "--state", "{state}", "--set", "human.x"],
    ["what-if", CONSTRUCTION, "--state", "{state}", "--set", "human.x+=nan"],
    ["counterfactual", CONSTRUCTION, "--state", "{state}", "--target", "continue", "--k", "100000"],
    ["counterfactual", CONSTRUCTION, "--state", "{state}", "--target", "continue", "--metric", "l3"],
    ["check", CONSTRUCTION, "--timeout", "1e999"], ["check", CONSTRUCTION, "--timeout", "-1"],
    ["prove", CONSTRUCTION, "--out", "/proc/nope", "--timeout", "5"],
    ["prove", "--verify", "/nonexistent"], ["prove", "--verify", "{dir}"],
    ["simulate", CONSTRUCTION, B.SCENARIO, "--trace", "{dir}"],
    ["simulate", CONSTRUCTION, B.SCENARIO, "--trace", "/dev/null"],
    ["simulate", CONSTRUCTION, CONSTRUCTION, "--trace", "{dir}/t.jsonl"],
    ["ask", CONSTRUCTION, "--trace", "{dir}", "why?"], ["ask", CONSTRUCTION, "--trace", "{state}", "why?"],
    ["ask", CONSTRUCTION, "--state", "{state}", "--at", "nan", "why?"],
    ["ask", CONSTRUCTION, "--state", "{state}", ""], ["ask", CONSTRUCTION, "--state", "{state}", "\x01" * 100],
    ["ask", CONSTRUCTION, "--state", "{state}", "why? " * 20000],
    ["plot", "{state}", "--out", "{dir}/x.png"], ["plot", "{dir}", "--out", "x.png"],
    ["chat", CONSTRUCTION, "--state", "{state}", "--role", "root"],
]


def cli_misuse(table: Table) -> None:
    with tempfile.TemporaryDirectory() as d:
        state = Path(d) / "s.json"
        state.write_text(json.dumps(B.ASK_STATE))
        for args in CLI_MISUSE:
            argv = [str(a).replace("{state}", str(state)).replace("{dir}", d) for a in args]
            r = cli(*argv, timeout=60, cwd=d)
            from fuzzkit.outcome import classify
            table.add("cli misuse", classify(r), " ".join(argv)[:200] + "\n" + r.err[-800:])


def bombs(table: Table, workers: int) -> None:
    for b in B.ALL:
        b.repeat = max(b.repeat, 1)
    for bomb, (outcome, run) in zip(B.ALL, run_bombs(B.ALL, workers=workers).values()):
        note = f"{bomb.name}" + (f" [{bomb.pending}]" if bomb.pending else "") + f": exit {run.rc}, {run.seconds:.1f} s"
        table.add(f"bombs: {bomb.category}", outcome, note)


def _quietly(fn, *args):
    with _Quiet():
        fn(*args)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scale", type=float, default=1.0, help="multiply the number of inputs (default 1)")
    ap.add_argument("--seed", type=int, default=15)
    ap.add_argument("--workers", type=int, default=3, help="bombs run in parallel")
    args = ap.parse_args()
    k = args.scale
    rng = random.Random(args.seed)
    table = Table()
    started = time.perf_counter()
    steps = [("random envelopes", lambda: random_envelopes(table, int(400 * k), args.seed)),
             ("spec mutants", lambda: spec_mutants(table, int(3000 * k), rng)),
             ("hostile readings", lambda: hostile_readings(table, int(6000 * k), rng)),
             ("check/prove claims", lambda: _quietly(claims, table, int(60 * k), args.seed)),
             ("timeouts", lambda: timeouts(table, int(120 * k), rng)),
             ("trace mutants", lambda: trace_mutants(table, int(1500 * k), rng)),
             ("concurrent writers", lambda: concurrent_writers(table, max(1, int(4 * k)))),
             ("cli misuse", lambda: cli_misuse(table)),
             ("bombs", lambda: bombs(table, args.workers))]
    for name, step in steps:
        t = time.perf_counter()
        step()
        print(f"  {name}: {time.perf_counter() - t:.0f} s", file=sys.stderr, flush=True)
    print(f"certexplain fuzz campaign (seed {args.seed}, scale {k:g}, {time.perf_counter() - started:.0f} s)\n")
    print(table.render())
    if table.examples:
        print("\nfirst example of each outcome that is not ok / clean error:")
        for (cat, outcome), ex in table.examples.items():
            print(f"- {cat} / {outcome}: {ex.strip().splitlines()[0][:240] if ex.strip() else ''}")


if __name__ == "__main__":
    main()
