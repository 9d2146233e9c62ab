"""The project's benchmarks: figures printed, not judged (the tests only check that each one runs).

Not part of the installed library; run them from the repository root, one module per benchmark:

    python -m benchmarks.floor              the floor: three empty pythonfmu FMUs stepped with the loop's calls
    python -m benchmarks.plant_step         the plant per 2.5 ms step: via fmpy, called directly, an empty FMU
    python -m benchmarks.closed_loop        a closed loop's real-time factor on both back ends (FMUs, plain)
    python -m benchmarks.two_axes           a two-axis step against a one-axis step
    python -m benchmarks.fmi_calls          single FMI calls into the plant FMU
    python -m benchmarks.integrator_variants the plant integrator's variants: substeps against the error to Radau
    python -m benchmarks.figures            pztsim run with figures against the same run with --no-plots
    python -m benchmarks.studies            a study's samples per core on both back ends (fmu, auto)
    python -m benchmarks.sweep_throughput   a sweep on local Dask workers against the same samples in one process
    python -m benchmarks.sweep_profiler     the sweep with the workers' statistical profiler on and off
    python -m benchmarks.sweep_idle         the CPU an idle sweep cluster's own event loops take
    python -m benchmarks.vector_ceiling     the plant's right-hand side per sample: scalar against numpy over samples

``pztsim bench`` runs closed_loop (which measures the floor beside it), plant_step, two_axes and fmi_calls,
printing every figure also as a ratio to that floor, ``pztsim bench --figures [--repeat N]`` the figures' cost, ``pztsim bench --studies`` the studies per core,
``pztsim bench --sweep [--repeat N]`` the sweep throughput (from a
source checkout: pztsim/cli.py finds this folder next to the pztsim package).  Each module has
``main(argv) -> int`` and ``--help``.
"""
