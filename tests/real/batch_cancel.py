"""Run inside the real-Blender root (``real-blender sh -- python3 tests/real/batch_cancel.py DIR CLIP``, KILL=1 for
SIGKILL instead of SIGINT): the installed extension's ``blender -b -P batch.py -- --workers 2`` on 14 tiny jobs, the
signal after the first finished job; prints RESULT (exit code, stop and workers-gone seconds, the report's counts,
what was left) and RESUME (the --resume run after it) as JSON lines for tests/real/test_real_batch_cancel.py."""
import json, os, signal, subprocess, sys, time, shutil
from pathlib import Path
EXT = "/root/.config/blender/4.3/extensions/user_default/kirin"
d = Path(sys.argv[1])
shutil.rmtree(d, ignore_errors=True); d.mkdir(parents=True)
jobs = d / "jobs.jsonl"
jobs.write_text("".join(json.dumps({"id": f"j{i:02d}", "preset": "dog", "motions": [sys.argv[2]]}) + "\n" for i in range(14)))
out = d / "out"
def kids(pid):
    res = []
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                if int((p / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid: res.append(int(p.name))
            except Exception: pass
    return res
def alive(pid):
    try: return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] not in ("Z", "X")
    except OSError: return False
pr = subprocess.Popen(["blender", "-b", "--factory-startup", "-P", f"{EXT}/batch.py", "--", "--jobs", str(jobs), "--out", str(out), "--workers", "2"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
seen = []
for line in pr.stdout:
    seen.append(line)
    if ": ok in" in line: break
ws = kids(pr.pid)
KILL = os.environ.get("KILL") == "1"
t0 = time.monotonic(); pr.send_signal(signal.SIGKILL if KILL else signal.SIGINT)
rest = pr.stdout.read(); pr.wait(); stop = time.monotonic() - t0
while any(alive(w) for w in ws) and time.monotonic() - t0 < 10: time.sleep(0.02)
gone = time.monotonic() - t0
rep = json.loads((out / "report.json").read_text()) if (out / "report.json").exists() else {}
left = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.name.startswith("kirin-batch-") or (p.is_file() and p.name.startswith(".")))
print("RESULT", json.dumps({"rc": pr.returncode, "workers": ws, "stop_s": round(stop, 2), "workers_gone_s": round(gone, 2),
      "alive": [w for w in ws if alive(w)], "status": rep.get("status"), "ok": rep.get("ok"), "cancelled": rep.get("cancelled"), "left": left}))
r = subprocess.run(["blender", "-b", "--factory-startup", "-P", f"{EXT}/batch.py", "--", "--jobs", str(jobs), "--out", str(out), "--workers", "2", "--resume"], capture_output=True, text=True)
rep = json.loads((out / "report.json").read_text())
print("RESUME", json.dumps({"rc": r.returncode, "status": rep["status"], "ok": rep["ok"], "skipped": rep["skipped"], "failed": rep["failed"]}))
if pr.returncode not in (130, -9):
    print("".join((seen + [rest])[-30:])[-3000:])
