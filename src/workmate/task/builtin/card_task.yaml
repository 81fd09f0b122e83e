# The card-making task of the card_task recordings (Abuduweili, Li and Liu, arXiv:1909.05089; described in
# ../shared/data/card_task/README.md). Action names are the recording's 12 labels (ids 0..11 in this order).
# Three groups; within each, the "take" actions come first (each followed by its retraction, labelled
# "bring item back"), then the remaining actions in their fixed order. No robot actions: the recordings are of
# a person alone. The groups may be done in any order: 3! = 6 plans.
name: card_task
description: >-
  Make a Baymax birthday card: form the base, stick Baymax on, write "Happy Birthday!", in any order.
motions: [taking, bringing_back, drawing, cutting, gluing, sticking, writing]
objects: [card, red_sharpie, baymax, scissors, glue_stick, black_sharpie, held_item]
# Nominal durations (s): mean clip length of each action for actor A (train split, 20 Hz).
actions:
  take_card: {motion: taking, object: card, description: take card, duration: 1.8}
  take_red_sharpie: {motion: taking, object: red_sharpie, description: take red sharpie, duration: 1.47}
  draw_lines: {motion: drawing, object: card, description: draw lines, duration: 2.4}
  take_baymax: {motion: taking, object: baymax, description: take Baymax, duration: 1.51}
  take_scissors: {motion: taking, object: scissors, description: take scissors, duration: 1.31}
  cut_out_baymax: {motion: cutting, object: baymax, description: cut out Baymax, duration: 6.95}
  take_glue_stick: {motion: taking, object: glue_stick, description: take glue stick, duration: 1.57}
  put_glue_on_baymax: {motion: gluing, object: baymax, description: put glue on Baymax, duration: 4.85}
  stick_baymax_on_card: {motion: sticking, object: card, description: stick Baymax on card, duration: 2.74}
  take_black_sharpie: {motion: taking, object: black_sharpie, description: take black sharpie, duration: 1.29}
  write_words: {motion: writing, object: card, description: write words, duration: 2.28}
  bring_item_back: {motion: bringing_back, object: held_item, description: bring item back (retraction after any take), duration: 1.19}
subtasks:
  form_the_base:
    steps: [take_card, bring_item_back, take_red_sharpie, bring_item_back, draw_lines]
  stick_baymax_on:
    steps: [take_baymax, bring_item_back, take_scissors, bring_item_back, take_glue_stick, bring_item_back,
            cut_out_baymax, put_glue_on_baymax, stick_baymax_on_card]
  write_happy_birthday:
    steps: [take_black_sharpie, bring_item_back, write_words]
