#!/usr/bin/env bash
# scripts/golden-compare.sh A B: compares two scripts/golden.sh trees file by file: JSON with
# timing keys (and fits against time) removed, stdout/stderr with times and ray rates masked,
# everything else (PLY, glTF, GLB, PNG, PFM, EXR, CSV) byte for byte. Exit 0 when identical.
A=$(realpath "$1"); B=$(realpath "$2"); bad=0
norm() { case "$1" in
  *.json) python3 - "$1" <<'PY'
import json,sys
def strip(v):
    if isinstance(v,dict): return {k:strip(x) for k,x in v.items() if not (k.endswith("_s") or k.startswith("time") or k in ("elapsed","threads"))}
    if isinstance(v,list): return [strip(x) for x in v if not (isinstance(x,dict) and x.get("against")=="time")]
    return v
print(json.dumps(strip(json.load(open(sys.argv[1]))),sort_keys=True,indent=0))
PY
  ;;
  *stdout|*stderr) sed -E -e "s#$2#OUT#g" -e 's/[0-9]+(\.[0-9]+)?(e-?[0-9]+)? ?(s|ms|µs|rays\/s|Mrays\/s)\b/T/g' -e '/^time:/d' "$1" ;;
  *) cat "$1" ;; esac; }
for f in $(cd "$A" && find . -type f | sort); do
  case "$f" in ./study/*.csv|./study/*.md|./study/*-vs-time.svg|./study/stdout) continue;; esac
  if [ ! -f "$B/$f" ]; then echo "MISSING in B: $f"; bad=1; continue; fi
  if ! cmp -s <(norm "$A/$f" "$A" 2>/dev/null) <(norm "$B/$f" "$B" 2>/dev/null); then echo "DIFFER: $f"; bad=1; fi
done
for f in $(cd "$B" && find . -type f | sort); do [ -f "$A/$f" ] || { echo "EXTRA in B: $f"; bad=1; }; done
[ $bad = 0 ] && echo "golden: identical"
exit $bad
