base: [_base/reference.yaml, _base/unified.yaml]
name: act_unified
description: ACT (Unified) - one ACT policy for both tasks, balanced batches, reference configuration
