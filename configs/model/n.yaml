# The "n" segmenter: MobileNetV4-conv-small encoder (smp "tu-" timm encoder, random init),
# a light PAN neck and a YOLOv8-seg head: 2.54 M parameters (1 class, 3 or 1 channels).
arch: yoloseg
encoder: tu-mobilenetv4_conv_small
neck_channels: [64, 96, 128]
proto_channels: 32   # Ultralytics' n uses 64; 32 saves 18 % of the FLOPs at 320 px
reg_max: 16
num_masks: 32
