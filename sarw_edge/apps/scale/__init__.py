"""The scale harness: H humans, R robots and N holograms in a room scaled to
fit them, every node of a real deployment, run for a fixed time under the
lockstep driver (what each node costs, deterministic) or live as real
processes over Zenoh (what rates and latencies it reaches), and the cost
curves drawn from a sweep of configurations (``docs/scale.md``).

    sarw-edge sim scale run --humans 4 --robots 4 --holograms 50 [--live]
    sarw-edge sim scale sweep --out runs/scale --doc docs/scale.md

Modules: :mod:`.config` (a configuration), :mod:`.room` (its scenario),
:mod:`.layout` (its nodes), :mod:`.headset` (the headset apps, rosbridge
clients of the gateways), :mod:`.probe` (what the harness watches),
:mod:`.lockstep_run` and :mod:`.live_run` (the two drivers),
:mod:`.figures` (one configuration's figures), :mod:`.curves` (fits and
budgets), :mod:`.report` (the note), :mod:`.cli`.
"""
