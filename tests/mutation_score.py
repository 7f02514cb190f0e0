"""``make mutation``'s report: the mutation score per package from mutmut's result files.

Reads ``mutants/pipeline/**/*.py.meta`` (mutmut 3: exit code of the judging test run per
mutant; 1 or 3 = killed, 0 = survived, timeouts count as killed, unchecked mutants are
reported apart) and prints killed / checked per package and in total.
"""

from __future__ import annotations

import json
import sys
from collections import Counter
from pathlib import Path

KILLED = {1, 3, 24, -24, 152, 255, 36}  # a failing test, a pytest error or a timeout
SURVIVED = {0}


def score(mutants: Path = Path("mutants")) -> dict[str, Counter]:
    by_package: dict[str, Counter] = {}
    for meta in sorted(mutants.glob("pipeline/**/*.py.meta")):
        package = meta.relative_to(mutants).parts[1]
        codes = json.loads(meta.read_text()).get("exit_code_by_key", {})
        count = by_package.setdefault(package, Counter())
        for code in codes.values():
            count["killed" if code in KILLED else "survived" if code in SURVIVED else
                  "not checked" if code is None else "other"] += 1
    return by_package


def main() -> None:
    by_package = score()
    if not by_package:
        sys.exit("no mutmut results under mutants/: run `make mutation` first")
    total = Counter()
    print(f"{'package':<12} {'killed':>7} {'survived':>9} {'not checked':>12} {'score':>7}")
    for package, count in sorted(by_package.items()):
        total += count
        checked = count["killed"] + count["survived"]
        print(f"{package:<12} {count['killed']:>7} {count['survived']:>9} {count['not checked']:>12} "
              f"{100 * count['killed'] / max(checked, 1):>6.1f}%")
    checked = total["killed"] + total["survived"]
    print(f"{'total':<12} {total['killed']:>7} {total['survived']:>9} {total['not checked']:>12} "
          f"{100 * total['killed'] / max(checked, 1):>6.1f}%")


if __name__ == "__main__":
    main()
