# Offline optical-flow tracks (any video). DIS flow (the default): measured more accurate and faster than LK.
out_dir: data/tracks/opencv
tracker: opencv
