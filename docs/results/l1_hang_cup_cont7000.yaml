ema: 0.9999
lr: 0.0001
lr_schedule: cosine
overrides:
  noise_scheduler_type: DDPM
  num_inference_steps: 100
preset: cpu
seed: 1
steps: 7000
pretrained: presets/hang_cup/runs/hang_cup_long64/policy
