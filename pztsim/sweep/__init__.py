"""Robustness studies: Monte Carlo and grid sweeps of a scenario on Dask (the library behind ``pztsim sweep``).

A sweep spec (TOML, SI units)::

    name = "x_cubic_5mms_plants"          # optional, default: the file's stem
    description = "..."                    # optional
    scenario = "../x_cubic_5mms.toml"      # relative to the spec file, or a bundled name: "x_cubic_5mms"
    samples = 200                          # Monte Carlo: number of samples (not allowed with values = [...])
    seed = 1                               # required when any key has uniform/normal draws

    [[vary]]
    key = "plant.Fc_pos"                   # plant.<param> | trajectory.<key> | controller.<label>.<param>
    uniform = [0.85, 1.15]                 # exactly one of uniform = [lo, hi], normal = [mean, sd], values = [...]
    relative = true                        # optional: the draw multiplies the scenario's value
    group = "friction_pos"                 # optional: keys of one group share one draw

Sampling.  Keys of one group share one draw: a uniform group one u in [0, 1) (each key lo + u (hi - lo)),
a normal group one z ~ N(0, 1) (each key mean + sd z), a values group one index (its lists have equal
lengths and are zipped).  A key without group is its own group.  With values entries the sweep is the
full factorial of the values groups (the last group varies fastest) and ``samples`` is not allowed;
random groups are then drawn once per grid point.  Sample i's draws come from
``numpy.random.default_rng([seed, i])``, one draw per random group in the order of the groups' first
appearance in the file: a pure function of (seed, i), whatever the number of workers or the cluster.

Every sample's scenario is built and validated on the client before anything is submitted: a range that
makes an impossible scenario for some draw fails up front (ScenarioError naming the spec file, the
[[vary]] key and the sample), nothing is run or written.

Execution.  Dask distributed: by default a LocalCluster of ``workers`` single-threaded worker processes
(default: the CPU count), an existing cluster at ``scheduler``, or a running ``client`` that the caller
keeps open across sweeps (one cluster start for many sweeps).  The client builds the FMUs once and
registers them as a worker plugin (the bytes are sent once per worker process, also to workers that join
or restart later); each worker process unpacks them once into a temporary folder keyed by their content
hash and loads them once (pztsim.runner.load_model).  Tasks are batches of samples.  Inside a batch
every (sample, controller) run that raises is retried once, then recorded with its error in ``status``;
a batch whose worker process dies is rescheduled by Dask, and a batch that Dask gives up on is split and
its samples submitted once more one by one before they are recorded as failed.

Results (only when ``out`` is given), in ``out/<name>/``, written atomically (pztsim/atomic.py):
samples.csv (one row per sample and controller, ordered by (sample, label): sample, label, each varied
key, every metric of summary.json's runs except the timing ``wall_s``, status), summary.json and, with
``plots``, sweep.png.  Floats are written with repr (shortest round trip): identical runs give identical
files.

Library rules as pztsim.runner: raise (ScenarioError/UserError for the user's mistakes), never print.

The modules, one job each: spec.py (the spec file, ``Vary``, ``SweepSpec``, the draws), samples.py (each
sample's validated scenario), worker.py (what runs in a Dask worker: the FMU plugin, ``run_batch``), run.py
(the client side: the cluster, submitting, collecting; ``sweep``), tables.py (``SweepResult``,
samples.csv, summary.json, the printed tables), plots.py (sweep.png).
"""

from .run import LOCAL_CLUSTER_CONFIG, Connection, run_scenarios, start_client, sweep
from .samples import relative_bases, sample_scenarios
from .spec import SweepSpec, Vary, load_spec
from .tables import SweepResult, format_table, markdown_table, samples_csv, summarize

__all__ = ["LOCAL_CLUSTER_CONFIG", "Connection", "run_scenarios", "SweepResult", "SweepSpec", "Vary", "format_table", "load_spec",
           "markdown_table", "relative_bases", "sample_scenarios", "samples_csv", "start_client", "summarize",
           "sweep"]
