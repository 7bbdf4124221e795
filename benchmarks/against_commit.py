#!/usr/bin/env python3
"""Source-checkout entry point of :mod:`validation.benchmarks.against_commit` (the code and its docs are
there, so an installed wheel runs it too: ``python -m validation.benchmarks.against_commit``)."""
from validation.benchmarks.against_commit import main

if __name__ == "__main__":
    main()
