"""Compare which rendering every simulation of every test ran in two runs of the suite.

``python .ci/compare_engine_paths.py first.json second.json``: exit 1 (listing them) when a
test that ran in both took another path in the second (issue 20: a warm cache must not
change what a test exercises).
"""

import json
import sys

first, second = (json.load(open(p)) for p in sys.argv[1:3])
common = sorted(set(first) & set(second))
diff = [t for t in common if first[t] != second[t]]
for t in diff[:20]:
    print(f"{t}: {first[t]} -> {second[t]}")
print(f"engine paths: {len(common)} tests in both runs, {len(diff)} differ")
sys.exit(1 if diff else 0)
