"""Print, per record of a results.json, the largest |rendered - expected|, the smallest
headroom (tolerance minus error) over judged pixels, and the masked share.

    python scripts/headroom.py reports/latest/results.json
"""

import sys

from conformance.results import read_results


def main(path: str) -> None:
    results = read_results(path)
    print(f"{'case':30s} {'backend/expectation':22s} {'status':8s} {'max |err|':>10s} {'min headroom':>13s} "
          f"{'max err/tol':>11s} {'masked':>8s}")  # fmt: skip
    for r in results["records"]:
        m = r["metrics"]
        if not m:
            continue
        print(f"{r['case']:30s} {r['backend'] + '/' + r['expectation']:22s} {r['status']:8s} "
              f"{m['max_abs_error']:10.2e} {m['min_headroom']:13.2e} {m['max_error_over_tolerance']:11.3f} "
              f"{100 * m['masked_share']:7.2f}%")  # fmt: skip


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "reports/latest/results.json")
