"""Linear analysis of a design on a plant model: transfer functions, margins and stability, the
tuning assistant with its loop screen and search, Nyquist counts, the paper's decision tree, and
the controller in transfer-function form.

Modules:

- ``transfer``: Transfer-function forms of linear ADRC (paper sect. 3.1 and 3.3), continuous and
  discrete.
- ``analysis``: Frequency-domain analysis of ADRC loops (paper sect. 3.2): margins, stability,
  G_YD, G_UN, G_ER, continuous and discrete.
- ``assistant``: The tuning assistant: the highest-bandwidth ADRC tuning that meets stated
  targets.
- ``loopscreen``: A plant's ADRC loop evaluated for many tunings at once: the tuning assistant's
  lattice (:func:`adrc_mj.linear.assistant.tune`).
- ``search``: The tuning assistant's search (:func:`adrc_mj.linear.assistant.tune`): targets, a
  dense lattice of tunings evaluated at once, and the feasible islands with their upper edges
  refined.
- ``nyquist``: Margins and the Nyquist count of discrete loops from their sampled open loop,
  vectorised over loops: the one implementation of the sampled margins, used by
  :func:`adrc_mj.linear.analysis.loop_analysis` (``method="sampled"``) and by the tuning
  assistant's lattice (:mod:`adrc_mj.linear.loopscreen`).
- ``decision``: The paper's heuristic decision tree for choosing an ADRC structure (Fig. 10,
  fig:Decision_tree_ADRC), rebuilt from the text of its sections 3.2, 3.3, 4 and the appendix
  (the figure itself is not in the source).
- ``tf_controller``: The realizable transfer-function form of discrete ADRC (paper sect. 3.3,
  Fig. 9).
"""
