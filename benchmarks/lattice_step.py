#!/usr/bin/env python3
"""Source-checkout entry point of :mod:`validation.benchmarks.lattice_step` (the code and its docs are
there, so an installed wheel runs it too: ``python -m validation.benchmarks.lattice_step``)."""
from validation.benchmarks.lattice_step import main

if __name__ == "__main__":
    main()
