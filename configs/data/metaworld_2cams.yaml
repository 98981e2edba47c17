# Two cameras, 25 demos per task (AVDC's Meta-World protocol uses several corner cameras).
out_dir: data/metaworld_2cams
episodes: 25
cameras: [corner, corner2]
