# The "n" segmenter: MobileNetV4-conv-small encoder (smp "tu-" timm encoder, random init),
# a light PAN neck and a YOLOv8-seg head: 2.60 M parameters (1 class, 3 or 1 channels).
arch: yoloseg
encoder: tu-mobilenetv4_conv_small
neck_channels: [64, 96, 128]
proto_channels: 64
reg_max: 16
num_masks: 32
