# PARC on a real camera in a real kitchen: what `parc run --source realsense:// --library kitchen-coco`
# chooses by itself (parc.choices.choose_defaults), written out so that it can be changed.
#   parc run --config docs/examples/kitchen-coco.yaml
#   parc run --config docs/examples/kitchen-coco.yaml --source kitchen.mp4     # a video instead of the camera
# Needs the hands extra (pip install 'parc-robotics[hands]'); the Yolo-Fastest model is fetched on first use
# (parc models fetch yolo-fastest-1.1-xl). See docs/perception.md and docs/pipeline.md.
source: realsense://
library: kitchen-coco                  # shipped library over COCO objects: Hold(cup), Hold(bottle), Hold(bowl), …
detector:
  kind: darknet+mediapipe              # COCO objects (Yolo-Fastest-1.1-XL, OpenCV DNN) + MediaPipe hands
  settings:
    darknet: {model: yolo-fastest-1.1-xl, input_size: 320}
mapping: coco-kitchen                  # hand = hand; cup → Hold(cup), wine glass → Hold(wine glass), …
depth: {grid: 5, threshold_m: 0.5}     # Algorithm 1 (ignored without a depth stream: colour only)
fusion: 0.2                            # Eq. 2 weight λ
recognizer: {kind: particle, seed: 0}
sinks:
  - {kind: jsonl, path: parc-out/kitchen/events.jsonl}
