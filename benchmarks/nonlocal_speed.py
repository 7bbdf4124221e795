#!/usr/bin/env python3
"""Source-checkout entry point of :mod:`validation.benchmarks.nonlocal_speed` (the code and its docs are
there, so an installed wheel runs it too: ``python -m validation.benchmarks.nonlocal_speed``)."""
from validation.benchmarks.nonlocal_speed import main

if __name__ == "__main__":
    main()
