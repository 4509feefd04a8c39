"""The controller kernel: designs (the one source of gains), bandwidth tuning, the ZOH, the step
code generator, the scalar controllers and the C export.

Modules:

- ``design``: One ADRC design: the tuning parameters and everything derived from them.
- ``tuning``: Bandwidth tuning of linear ADRC: controller and (continuous or discrete) observer
  gains.
- ``discretize``: Zero-order-hold discretisation: the one implementation used by the ESO model,
  the LTI plants, the transfer-function forms and the loop analysis.
- ``codegen``: The one generator of every controller step: statement lists rendered as Python,
  numpy or C.
- ``controllers``: Discrete linear ADRC in output form (oADRC) and error form (eADRC), and a PID
  baseline.
- ``export``: C99 export of a discrete state-space ADRC: ``to_c(controller, name, out_dir)``.
"""
