#!/usr/bin/env python3
"""Source-checkout entry point of :mod:`validation.benchmarks.flow_work_precision` (the code and its docs are
there, so an installed wheel runs it too: ``python -m validation.benchmarks.flow_work_precision``)."""
from validation.benchmarks.flow_work_precision import main

if __name__ == "__main__":
    main()
