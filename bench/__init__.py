"""Benchmarks of jenkins-env: ``python -m bench [--quick] [--json] [--only NAME]``.

Each ``bench/bench_<area>.py`` has ``run(ctx) -> dict``; ``ctx.anchor_steps_per_s`` is
gymnasium's ``Reacher-v5`` measured in the same process, so rates can be given as ratios to it.
"""
