"""``pinfollow study``: the paper's experiment (section V) run with a person in the loop.

The participant's page and the operator's page (:mod:`pinfollow.study.display`), the
protocol (:mod:`pinfollow.study.protocol`, :mod:`pinfollow.study.order`), the loop that
runs a block at the config's rate (:mod:`pinfollow.study.engine`), the person's input
(:mod:`pinfollow.study.inputs`) and the session's LSL state outlet
(:mod:`pinfollow.study.state_outlet`). Nothing heavy is imported here.

Layer: above :mod:`pinfollow.fit`; it may import every layer below it (it builds each
condition as :mod:`pinfollow.batch.experiment` does, fits with :mod:`pinfollow.fit`, times
its loop with :mod:`pinfollow.bridge.timing`); only :mod:`pinfollow.cli` imports it.
"""
