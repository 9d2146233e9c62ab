"""Honest comparisons (issue #22): the FAT against the same law frozen and the fair PID, on held-out cases.

    python -m experiments.honest_comparisons list --set heldout2                 # the cases of a set
    python -m experiments.honest_comparisons run --set heldout2 --jobs 2 --law fat --law fat-frozen \\
        --law pid-fair --out /tmp/h2.json                                         # one run of some laws
    python -m experiments.honest_comparisons run --set heldout2 --law fat --fat Qf_inv=40 --out /tmp/q40.json
    python -m experiments.honest_comparisons variants --set heldout2 --jobs 2     # the runs the docs quote
    python -m experiments.honest_comparisons score results/heldout2_final.json    # the targets, each miss named
    python -m experiments.honest_comparisons tables                               # every table the docs quote
    python -m experiments.honest_comparisons loop [--fvd | --noise]               # the sampled loop's analyses
    python -m experiments.honest_comparisons diag heldout2 h041 fat               # one run's moves and rest

The modules: ``cases`` (the case generator of research22, its seeds and cases exactly; the laws; the runner;
the variants), ``score`` (the targets), ``tables``, ``adapt_loop`` (the learning rate against the loop mode's
damping), ``diag``.  Every run is ``pztsim.run(scenario, backend="plain")``.  The stored results
(``results/heldout2_*.json``, ``results/committed_final.json``) are what the docs quote; ``variants``
rewrites them.  Quoted in docs/controllers.md, docs/results.md and docs/changelog.md.
"""
