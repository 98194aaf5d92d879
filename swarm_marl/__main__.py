"""``python -m swarm_marl``: the same command line as ``swarm-marl`` (see :mod:`swarm_marl.benchmark.cli`)."""

from swarm_marl.benchmark.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
