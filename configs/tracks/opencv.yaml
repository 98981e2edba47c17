# Offline optical-flow tracks (any video). DIS flow: measured more accurate and faster than LK.
source: metaworld
data: data/metaworld
out_dir: data/tracks/opencv
tracker: opencv
opencv:
  method: dis
