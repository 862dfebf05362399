"""The paper's test protocol and Table I, apart from the command lines that use them.

- ``runs``: finding and reading finished run directories (the one loader of ``evaluate``,
  ``archive`` and ``report``);
- ``controllers``: what is tested, trained controllers and the planner alike;
- ``protocol``: the greedy test (targets, one batched greedy trial, per-episode figures);
- ``table_one``: Table I, success by angle and the statistics, as rows;
- ``study``: a study's runs through the protocol into ``--out``'s files;
- ``statistics`` (Table I's intervals and paired tests of controllers), ``seed_statistics``
  (over seeds: IQM, stratified bootstrap, Mann-Whitney and rliable's aggregates),
  ``paired_tests`` (exact paired tests over seeds, Holm's correction) and ``tables`` (CSV
  and markdown writers).

Nothing here imports the tools (``evaluate``, ``archive``, ``report``) or the training loop.
"""
