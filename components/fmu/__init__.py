"""FMU export of the components: one generic pythonfmu adapter and the builder.

``adapter`` turns any component class into a pythonfmu ``Fmi2Slave``; ``build`` writes
``fmus/<fmu_name>.fmu`` for every class in ``components.REGISTRY`` (``build_all``,
``ensure_built``). Import them explicitly; this package imports nothing on its own so that
the FMU's bundled copy of ``components`` stays light.
"""
