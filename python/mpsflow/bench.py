"""``python -m mpsflow.bench engine|solver|scaling|accuracy|effects``: the benchmarks under their
command-line name; they live in :mod:`mpsflow.studies.bench`."""

from .studies.bench import main

if __name__ == "__main__":
    main()
