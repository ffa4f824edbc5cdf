#!/usr/bin/env python3
"""`make demo`: the main job. Until the walking graph lands it prints the model's evidence:
Table 10.1 reproduced for all four legs, the reachability of the thesis' walking targets
(DIGEST erratum 7) and the reachable gait proposed for the path planner."""

import sys

from nbt_model.report import full_report


def main(argv: list[str] | None = None) -> int:
    print(full_report())
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
