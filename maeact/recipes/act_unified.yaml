base: [_base/reference.yaml, _base/unified.yaml]
paper_row: act_unified
name: act_unified
description: ACT (Unified) - one ACT policy for both tasks, balanced batches, reference configuration
