preset: cpu
overrides: {noise_scheduler_type: DDPM, num_inference_steps: 100}
steps: 7000
batch: 32
lr: 0.0001
seed: 1
ema: 0.9999
lr_schedule: cosine
warmup_steps: 500
encoder_stages: 2
image_resize: [64, 64]
pretrained: table1/runs/cut64_128/build_bridge_1+aug/policy  # the 1+aug cell's policy
