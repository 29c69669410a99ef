# Navigability prompt database (paper: "Navigability Middleware", appendix "Text Prompt Generation").
# Slots: [..] description, (..) state, {..} object; a|b|c expands in place; a slot naming its
# level ([desc], (state), {object}) takes the set's list. `rover-fw prompts show builtin:navigability`
name: navigability
description: free, drivable floor (positive) against obstacles, clutter and uninformative views (negative)
positive:
  templates:
    - "a photo of a (flat|open|wide|clear) {floor|ground|hallway}"   # the paper's example
    - "a [desc] photo of a (state) {object}"
    - "a [desc] image of a (state) {object}"
    - "a (state) {object}"
  desc: ["clear"]
  state: ["clean|clear|wide|flat|open|empty"]
  object: ["floor|ground|hallway|corridor"]
negative:
  templates:
    - "a [cropped|bad|incomplete] photo of a (blocked|messy|cluttered) {scene|space}"  # paper
    - "a photo of a (large|way blocking) {object|item}"                                 # paper
    - "a [desc] photo of a (state) {object}"
    - "a (meaningless) photo"                      # selective integration: stops before {object}
    - "a [blurry|corrupted] image"
    - "a photo with no {context|texture|information}"                                   # paper
  desc: ["close-up|cropped"]
  state: ["narrow|blocked|way blocking"]
  object: ["wall|door|box|furniture|obstacle"]
