"""`certexplain check SPEC` and `certexplain prove SPEC [--out DIR]` / `prove --verify DIR`."""
from __future__ import annotations

import json

from ..cli import emit
from ..envelope import load
from ..errors import CertexplainError, UsageError
from .common import add_spec, add_timeout
from .progress import live, wanted


def _timeout(p) -> None:
    add_timeout(p, 10.0, "per solver question, in seconds (a timeout is 'unknown', never a yes)")


def register(sub) -> None:
    p = sub.add_parser("check", help="find inconsistencies in an envelope (exit 1 on errors)")
    add_spec(p)
    p.add_argument("--format", choices=["text", "json", "sarif"], default=None,
                   help="text (default), json (as --json) or sarif (SARIF 2.1.0, for editors and CI)")
    _timeout(p)
    p.set_defaults(run=run_check)

    p = sub.add_parser("prove", help="prove the envelope's obligations with z3 and cvc5")
    p.add_argument("spec", metavar="SPEC", nargs="?", help="envelope spec (TOML)")
    p.add_argument("--out", metavar="DIR", default="proofs",
                   help="write certificates to DIR/<envelope-id>/ (default: proofs)")
    p.add_argument("--no-certificates", action="store_true", help="prove without writing files")
    p.add_argument("--verify", metavar="DIR", help="re-check the certificates in DIR "
                   "(a proofs/<envelope-id> directory, or proofs/ for all of them)")
    p.add_argument("--spec", dest="spec_option", metavar="SPEC",
                   help="with --verify: the spec (default: the path the certificate records)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    add_timeout(p, None, "per solver question, in seconds (default 10; 60 with --verify: a "
                "certificate's re-check may take its time on a busy machine; a timeout is "
                "'unknown', never a yes)")
    p.set_defaults(run=run_prove)


def _ms(args) -> int:
    return max(1, round(args.timeout * 1000))      # 0 ms would mean "no limit" to a solver


def run_check(args) -> int:
    from ..verify.check import check
    fmt = args.format or ("json" if args.json else "text")
    if args.json and fmt != "json":
        raise UsageError(f"--json and --format {fmt} disagree; give one")
    env = load(args.spec, lenient=True)
    ms = _ms(args)
    args.json = fmt == "json"
    with live(f"check {env.id}", enabled=wanted(args)) as progress:
        report = check(env, timeout_ms=ms, progress=progress)
    if fmt == "sarif":
        from ..verify.sarif import to_sarif
        print(json.dumps(to_sarif(report, args.spec), default=str))
    else:
        emit(args, report.to_json(), report.text())
    return 0 if report.consistent else 1


VERIFY_TIMEOUT = 60.0


def run_prove(args) -> int:
    from ..verify import certificate
    from ..verify.prove import prove
    if args.timeout is None:
        args.timeout = VERIFY_TIMEOUT if args.verify else 10.0
    ms = _ms(args)
    if args.verify:
        if args.spec and args.spec_option:
            raise CertexplainError("give the spec once: either SPEC or --spec SPEC")
        dirs = certificate.certificate_dirs(args.verify)
        spec = args.spec_option or args.spec
        if spec and len(dirs) > 1:
            raise CertexplainError(f"{args.verify} holds {len(dirs)} certificates; --spec needs "
                                   "one certificate directory")
        reports = [certificate.verify(d, spec, timeout_ms=ms) for d in dirs]
        ok = all(r.ok for r in reports)
        if len(reports) == 1:
            emit(args, reports[0].to_json(), reports[0].text())
        else:
            emit(args, {"verified": ok, "certificates": [r.to_json() for r in reports]},
                 "\n".join(r.text() for r in reports))
        return 0 if ok else 1
    if not args.spec:
        raise CertexplainError("prove needs SPEC (or --verify DIR)")
    if args.spec_option:
        raise CertexplainError("--spec is for --verify; give the spec as SPEC")
    env = load(args.spec, lenient=True)
    with live(f"prove {env.id}", enabled=wanted(args)) as progress:
        report = prove(env, timeout_ms=ms, progress=progress)
    if not args.no_certificates:
        try:
            certificate.write(report, args.spec, args.out)
        except OSError as e:
            raise CertexplainError(f"cannot write certificates under {args.out}: "
                                   f"{e.strerror or e}") from None
    emit(args, report.to_json(), report.text())
    return 0 if report.ok else 1
