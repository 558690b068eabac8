"""manipipe's benchmark suite: ``benchmarks/run.py`` discovers and runs the ``bench_*.py`` modules here.

This directory is a regular package on purpose: torchrl installs a namespace directory called
``benchmarks`` into site-packages, and a regular package found first on ``sys.path`` (the runner
puts the repository root there) always wins over namespace portions.
"""
