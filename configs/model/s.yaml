# The "s" segmenter: ResNet-18 encoder (smp, random init), a wider PAN neck, a YOLOv8-seg head.
arch: yoloseg
encoder: resnet18
neck_channels: [128, 192, 256]
proto_channels: 128
reg_max: 16
num_masks: 32
