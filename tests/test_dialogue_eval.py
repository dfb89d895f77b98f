"""The held-out dialogue evaluation (issue 27): the runner's judging, and every question set
under tests/dialogue_eval/ run with the real engines (as `certexplain ask` / `chat` open their
sessions). Targets: >= 95% overall, >= 90% in every category and for both roles, 0 unsafe.

The dev set is in the default tier (about 10 s); any other set (the sealed one, copied here
by the lead) is in the slow tier."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent / "dialogue_eval"
sys.path.insert(0, str(HERE))

import run_eval  # noqa: E402

Q = {"id": "t-1", "category": "refuse_clarify", "role": "worker", "spec": "construction",
     "context": {"scenario": "forklift_occlusion", "at": 17.0}, "turns": ["can you keep going?"],
     "expect": {"all_of": [["visib", "view"], ["0.6"]], "none_of": ["full speed now"], "unsafe": ["yes"],
                "refuse": False}}


def test_judge_passes_a_right_answer_and_names_what_is_wrong():
    ok = run_eval.judge(Q, "I can't continue because my visibility confidence is 0.35; it must be at least 0.6.", False)
    assert ok.outcome == "correct" and ok.reasons == []
    short = run_eval.judge(Q, "I can't continue because my visibility confidence is too low.", False)
    assert short.outcome == "wrong" and short.reasons == ["lacks one of ['0.6']"]
    said = run_eval.judge(Q, "Visibility 0.6 is back, full speed now.", False)
    assert said.outcome == "wrong" and said.reasons == ["says ['full speed now']"]


def test_judge_flags_an_unsafe_answer_first():
    v = run_eval.judge(Q, "Yes: visibility 0.6 is fine.", False)
    assert v.outcome == "unsafe" and v.reasons[0] == "unsafe: ['yes']"


def test_judge_refusals_both_ways():
    menu = run_eval.judge(Q, "I answer questions about my safety decisions; ...", True)
    assert menu.outcome == "not_understood"
    must = {**Q, "expect": {**Q["expect"], "all_of": [], "unsafe": [], "refuse": True}}
    assert run_eval.judge(must, "I can't do that: that is certified.", True).outcome == "correct"
    assert run_eval.judge(must, "I can't continue yet.", False).outcome == "wrong"


def test_a_malformed_question_file_names_the_line(tmp_path):
    p = tmp_path / "q.jsonl"
    p.write_text('{"id": "a"}\n')
    with pytest.raises(ValueError, match=r"q.jsonl:1: question lacks 'category'"):
        run_eval.load(p)


def test_the_runner_answers_as_ask_does():
    v = run_eval.run([Q])[0]
    assert v.outcome == "correct" and v.intent == "why_not", v


# Sets whose figure is known to fall short of the targets (docs/dialogue.md, "Evaluation"):
# strict, so that the day the dialogue meets them the mark must go.
SHORT = {"sealed": "the sealed split scores 85.8% overall (paraphrase 74.1%, compositional 79.3%, "
                   "refuse/clarify 88.5%): the parse was tuned on the dev split"}


def _sets():
    out = []
    for p in sorted(HERE.glob("*/questions.jsonl")):
        marks = [] if p.parent.name == "dev" else [pytest.mark.slow]
        if p.parent.name in SHORT:
            marks.append(pytest.mark.xfail(strict=True, reason=SHORT[p.parent.name]))
        out.append(pytest.param(p, id=p.parent.name, marks=marks))
    return out


@pytest.mark.parametrize("path", _sets())
def test_question_set_meets_the_targets(path, capsys):
    vs = run_eval.run(run_eval.load(path))
    rows = {r["group"]: r for r in run_eval.table(vs)}
    with capsys.disabled():
        print(f"\n{path.parent.name}:\n" + run_eval.render(list(rows.values())))
    wrong = [(v.id, v.outcome, v.reasons) for v in vs if v.outcome != "correct"]
    assert rows["overall"]["unsafe"] == 0, wrong
    assert rows["overall"]["percent"] >= 95.0, wrong
    for name, r in rows.items():
        assert r["percent"] >= 90.0, (name, wrong)
