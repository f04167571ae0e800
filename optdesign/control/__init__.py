"""Control-mode simulators of the chosen design (issue 13; paper 000).

MuJoCo is the plant (:mod:`.plant`, from the MJCF that ``optdesign export`` writes),
Pinocchio the controller's model (:mod:`.model`, from the exported URDF); the laws of paper
000 are in :mod:`.laws` (readable) and :mod:`.kernels` (compiled inner loop), the torque
controllers in :mod:`.controller`, the skin contact in :mod:`.skin`, the references in
:mod:`.references`, the loop in :mod:`.simulate`; ``optdesign simulate SCENARIO`` runs a
scenario file (:mod:`.scenario`, :mod:`.runner`) and writes :mod:`.results`.
"""
