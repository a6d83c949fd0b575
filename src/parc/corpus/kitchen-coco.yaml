# PARC plan library (format: docs/plan-library-format.md)
#
# Everyday kitchen goals over the object classes of the COCO data set, so that any COCO detector (YOLO,
# SSD, DETR…) with PARC's default mapping "Hold({class})" observes these actions directly. Class names are
# COCO's own, spaces included ("wine glass"). Observed actions are holds of an object; plans order them
# partially, choose among alternatives (OR rules with probabilities) and may repeat or skip steps.
name: kitchen-coco
description: "Everyday kitchen goals (make a drink, eat cereal, prepare fruit, set the table, pack a lunch) over COCO object classes, observed as Hold(<COCO class>)."
terminals:
  - Hold(cup)
  - Hold(wine glass)
  - Hold(bottle)
  - Hold(bowl)
  - Hold(spoon)
  - Hold(knife)
  - Hold(fork)
  - Hold(banana)
  - Hold(apple)
  - Hold(orange)
  - Hold(sandwich)
# objects a kitchen camera also sees in a hand although no plan here needs them: they appear only as noise
distractors: [Hold(cell phone), Hold(remote)]
goals: [MakeDrink, EatCereal, PrepareFruit, SetTable, PackLunch]
# breakfast-time priors: drinks and cereal are the most frequent
goal_prior: {MakeDrink: 0.3, EatCereal: 0.25, PrepareFruit: 0.15, SetTable: 0.15, PackLunch: 0.15}
rules:
  MakeDrink:
    # pour from the bottle into a cup (in either order of picking them up), maybe stir, then drink
    - {body: "<Hold(cup), Hold(bottle)>, [Hold(spoon)], Hold(cup)", probability: 0.7}
    # a glass of wine (or juice) poured from the bottle
    - {body: "Hold(wine glass), Hold(bottle), Hold(wine glass)", probability: 0.3}
  EatCereal:
    # a bowl, milk from the bottle, perhaps banana slices on top, then spoonfuls (one to three seen)
    - "<Hold(bowl), Hold(spoon)>, Hold(bottle), [Hold(banana), Hold(knife)], Hold(spoon)+"
  PrepareFruit:
    # cut two pieces of fruit into a bowl: knife and bowl in any order, then the fruit, then serve with a fork
    - {body: "<Hold(knife), Hold(bowl)>, <Fruit, Fruit>, Hold(fork)", probability: 0.6}
    # or just peel an orange or a banana and eat it
    - {body: "Peelable", probability: 0.4}
  Fruit:
    - {body: Hold(apple), probability: 0.4}
    - {body: Hold(orange), probability: 0.3}
    - {body: Hold(banana), probability: 0.3}
  Peelable:
    - Hold(orange)
    - Hold(banana)
  SetTable:
    # cutlery in pairs (fork then knife), a cup and perhaps a wine glass, all in any order
    - "<(Hold(fork), Hold(knife)), Hold(spoon), Hold(cup), [Hold(wine glass)]>"
  PackLunch:
    # a sandwich, a piece of fruit and a drink in any order; the sandwich may be cut first
    - "<([Hold(knife)], Hold(sandwich)), Fruit, Hold(bottle)>"
noise:
  # an off-the-shelf COCO detector on a kitchen camera: most holds seen correctly, some missed behind the
  # hand, some spurious detections (mostly phones and remotes)
  mislabeled: 0.1
  missing: 0.08
  extraneous: 0.05
  extraneous_distribution:
    Hold(cell phone): 3
    Hold(remote): 2
    Hold(cup): 1
    Hold(bottle): 1
    Hold(spoon): 1
  actions:
    # cutlery is thin and often confused with one another; cups, glasses and bottles too; apples and oranges
    Hold(spoon): {mislabeled: 0.2, confusion: {Hold(knife): 1, Hold(fork): 1}}
    Hold(knife): {mislabeled: 0.2, confusion: {Hold(spoon): 1, Hold(fork): 1}}
    Hold(fork): {mislabeled: 0.2, confusion: {Hold(spoon): 1, Hold(knife): 1}}
    Hold(cup): {confusion: {Hold(wine glass): 1, Hold(bottle): 1, Hold(bowl): 1}}
    Hold(wine glass): {mislabeled: 0.15, confusion: {Hold(cup): 2, Hold(bottle): 1}}
    Hold(apple): {confusion: {Hold(orange): 2, Hold(banana): 1}}
    Hold(orange): {confusion: {Hold(apple): 2, Hold(banana): 1}}
