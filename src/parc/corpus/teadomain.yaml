# PARC plan library (format: docs/plan-library-format.md)
#
# The paper's "Teadomain" (PARC paper §IV-B): plans {Tea-making, Choco-making, Coffee-making}, the one
# action Hold(x), and its 10 object classes {Teakettle, Teapot, Teabag, Mug, Milk, Coffee, Coffeemaker,
# Chocolate, Water pitcher, Can}, written as lower-case identifiers (teakettle, ..., waterpitcher, can).
# The three example plans of §IV-B are copied verbatim (the paper's "Choco" is the class Chocolate and
# "water" the class Water pitcher); the tea plan follows Fig. 3.
name: teadomain
description: "The paper's kitchen domain: Tea-, Choco- and Coffee-making with Hold(x) over its 10 object classes (PARC paper §IV-B, Fig. 3)."
terminals:
  - Hold(teakettle)
  - Hold(teapot)
  - Hold(teabag)
  - Hold(mug)
  - Hold(milk)
  - Hold(coffee)
  - Hold(coffeemaker)
  - Hold(chocolate)
  - Hold(waterpitcher)
  - Hold(can)
goals: [TeaMaking, ChocoMaking, CoffeeMaking]
rules:
  # Fig. 3: Get tea, Get mug and the sub-plan Boil water in any order, all before Fill mug
  # (Get tea = Hold(teabag), Get mug = Hold(mug), Fill mug = pour from the teapot: Hold(teapot))
  TeaMaking: <Hold(teabag), Hold(mug), BoilWater>, Hold(teapot)
  # Boil water, broken into terminal actions: fill the kettle from the water pitcher, then take the kettle
  BoilWater: Hold(waterpitcher), Hold(teakettle)
  ChocoMaking:
    - <Hold(teakettle), Hold(waterpitcher)>, Hold(mug), Hold(chocolate)
    - Hold(mug), Hold(milk), Hold(chocolate)
  CoffeeMaking: Hold(coffee), Hold(coffeemaker), Hold(waterpitcher), Hold(coffeemaker), Hold(mug), Hold(milk), Hold(mug)
noise:
  # perception noise for the object-based activity recogniser: 10 % of the actions mislabeled, 5 % missed,
  # 5 % spurious detections
  mislabeled: 0.1
  missing: 0.05
  extraneous: 0.05
  # a spurious "hold" is most often the distractor can; Hold(can) belongs to no plan
  extraneous_distribution: {Hold(teakettle): 1, Hold(teapot): 1, Hold(teabag): 1, Hold(mug): 1, Hold(milk): 1, Hold(coffee): 1, Hold(coffeemaker): 1, Hold(chocolate): 1, Hold(waterpitcher): 1, Hold(can): 3}
  actions:
    # the paper (§V) reports the most trouble with the coffeemaker and the milk, the classes with the fewest
    # training pictures
    Hold(coffeemaker): {mislabeled: 0.2}
    Hold(milk): {mislabeled: 0.2}
