# The paper recipe (SPEC sections 4, 5, 7): the schema's defaults, plus ImageNet-pretrained trunks as
# the paper and the released code start from (timm weights; offline, give
# model.encoder.weights_path=FILE or place them in the Hugging Face cache, or opt out with
# --set model.encoder.pretrained=false). Rebuilding a model from a checkpoint never needs them.
name: paper
model:
  encoder:
    pretrained: true
train:
  keep_checkpoints: best  # last.ckpt + best.ckpt (val mIoU), not 30 x 2 GB per run
