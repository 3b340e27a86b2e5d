"""The paper's tables and studies, reproduced on the simulated benchmark: Tables I–III and the
window sweep (``reproduce``), Table IV (``table4*``), the head-norm study and the label floor.
They use ``training``'s one trainer and checkpoint format; nothing outside this subpackage
imports it except the CLI."""
