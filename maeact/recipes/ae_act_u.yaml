base: [act_unified.yaml, _rows/ae.yaml]
name: ae_act_u
description: AE-ACT U - unified, expert queries (argmax psi), shared head, reference configuration
