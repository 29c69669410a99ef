# Target prompt database template (paper: "Navigability Middleware", target discovery).
# <target> is replaced by the target text ("a brown teddy bear"); negative prompts that share a
# content word with the target are dropped. `rover-fw prompts show builtin:target --target TEXT`
name: target
description: the mission target (positive, from the target text) against generic objects (negative)
positive:
  templates:
    - "a photo of <target>"
    - "a [desc] photo of <target>"
    - "an image of <target>"
    - "<target>"
  desc: ["clear|close-up|cropped|dark|blurry"]
negative:
  templates:
    - "a photo of an (unknown) {item|scene|object}"                                      # paper
    - "a photo of a {object}"
    - "a [desc] photo of a {object}"
  desc: ["cropped|blurry"]
  object: ["wall|floor|door|box|chair|table|shelf|cabinet|carpet|window|person|bag"]
