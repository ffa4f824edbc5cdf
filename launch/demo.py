#!/usr/bin/env python3
"""`make demo`: the main job. Until the walking graph lands it reports the model's evidence."""

import sys


def main(argv: list[str] | None = None) -> int:
    print("NBT demo: the model and walking graph are being built; see README.md.")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
