#!/bin/bash
# Reliability check of a resumed `data libero`: it works in /tmp and leaves the repository alone.
# kill -9 in the middle of `data libero`, rerun; compare with an uninterrupted run.
cd "$(dirname "$0")/../.."; export OMP_NUM_THREADS=1 MUJOCO_GL=egl
A="--suite libero_object --tasks [1,2] --episodes 1 --image_size [32,32] --workers 1"
rm -rf /tmp/k9_full /tmp/k9_kill
nice .venv/bin/amplify-wm data libero $A --out_dir /tmp/k9_full > /tmp/k9_full.log 2>&1
nice .venv/bin/amplify-wm data libero $A --out_dir /tmp/k9_kill > /tmp/k9_kill1.log 2>&1 &
P=$!
# kill once the first task file is done and the second is being written
while [ $(ls /tmp/k9_kill/*_demo.hdf5 2>/dev/null | wc -l) -lt 1 ]; do sleep 2; done
sleep 15
echo "before kill:"; ls -la /tmp/k9_kill
pkill -9 -P $P; kill -9 $P
sleep 2; echo "after kill:"; ls -la /tmp/k9_kill
nice .venv/bin/amplify-wm data libero $A --out_dir /tmp/k9_kill > /tmp/k9_kill2.log 2>&1
echo "after rerun:"; ls -la /tmp/k9_kill
grep -i "skipping" /tmp/k9_kill2.log
.venv/bin/python - <<'PY'
import h5py, numpy as np, glob, os
for f in sorted(glob.glob("/tmp/k9_full/*_demo.hdf5")):
    g = "/tmp/k9_kill/" + os.path.basename(f)
    with h5py.File(f) as a, h5py.File(g) as b:
        def cmp(name, obj):
            if isinstance(obj, h5py.Dataset):
                assert np.array_equal(obj[()], b[name][()]), name
        a.visititems(cmp)
    print("identical:", os.path.basename(f))
PY
