# Which raised shapes people confuse. Validation only: never used in the fit.
name: shapes
finding: >-
  Six raised shapes. Square, triangle and inverted triangle are identified better than circle,
  rhombus and cross; circle and rhombus are confused with each other in both directions; the
  cross is confused with circle or rhombus; solid faces read best on embossed paper (no
  percentages published). On a 60 x 60 dot-matrix display (40 participants) square, right
  triangle and cross were recognised faster than circle, diamond and simple triangle, and the
  best rendering was a static outline with an empty inside.
measure: findings
human: {easy: [square, triangle, inverted_triangle], hard: [circle, rhombus, cross],
        circle_confused_with: rhombus, rhombus_confused_with: circle, outline_beats_solid_on_binary: true}
unit: ""
tolerance: 0
tolerance_kind: exact
used_in_fit: false
procedure:
  task: identification of one shape among six, explored; solid and outline renderings
  # The shapes' size is not in the sources: every size below is run and pooled (and reported
  # one by one), 7 to 13 pins = 17.5 to 32.5 mm at 2.5 mm pitch. The smallest keeps every side
  # above the APH guideline's minimum ("shapes with sides less than 1/2 inch long may not be
  # recognizable": 12.7 mm; American Printing House for the Blind, Guidelines for Design of
  # Tactile Graphics, 1997) and the cross's arms above its 1/4 inch (6.35 mm) for lines told
  # apart; the largest fits the pad's exploration in a few strokes.
  shape_pins: [7, 9, 11, 13]
  # Assumed: the plus drawn as five equal squares (arm width 1/3 of the box), the usual
  # geometric cross; the sources do not give the arm width. Rasterised by area coverage.
  cross_arm: 0.3333
citation:
  authors: Tu, Liao et al.
  year: null
  title: "Effects of tactile types on identification of tactile symbols"
  journal: "CRC Press book chapter (percentages not available)"
related:
  - "Bellik, Y.; Clavel, C. (2017). Geometrical shapes rendering on a dot-matrix display. Intelligent Human Computer Interaction (IHCI 2017), Lecture Notes in Computer Science 10688 (open access)."
  - "Loomis, J. M. (1990). A model of character recognition and legibility. Journal of Experimental Psychology: Human Perception and Performance 16(1):106-120."
