ema: 0.9999
lr: 0.0003
lr_schedule: cosine
warmup_steps: 500
overrides:
  noise_scheduler_type: DDPM
  num_inference_steps: 100
preset: cpu
seed: 1
steps: 12000
pretrained: table1/runs/build_bridge_30/policy
