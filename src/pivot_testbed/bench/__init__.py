"""The PIVOT benchmarks BM1-BM3: specs, run plans, methods, scoring, results tables and the report.

`workflow.plan_benchmarks(spec, scenes)` resolves a spec on scenes, `workflow.run_benchmarks(plan, out)` runs
it (resumable, one folder per run) into `out/results.parquet`; `report.write_report(out)` writes the tables,
figures and `report.md`. `pivot bench run | score | collect | report` are these functions.
"""
