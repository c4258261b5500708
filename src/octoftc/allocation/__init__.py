"""Control allocation: modes from the rank of the healthy columns (D8, D9), the weighted
pseudo-inverses of the paper and the defaults, and the allocator stages selected by
``allocation.kind``.

Like PX4's control allocator, nothing here knows an airframe: every allocator takes the
effectiveness matrix B (4 x n, from :func:`octoftc.effectiveness_matrix`), the fault report
and the limits, and returns rotor commands.
"""
