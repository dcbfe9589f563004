# ISO 8608 class C road at 20 m/s by the paper's shaping filter (Eq 29), independent left/right tracks.
profile: iso_shaping
duration: 20.0
seed: 1
