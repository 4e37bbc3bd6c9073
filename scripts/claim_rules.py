#!/usr/bin/env python3
"""Replays claim rules offline on `candidate_risk` CSVs (one per planner seed).

Each CSV lists, per held-out scene, the first 8 candidates that passed the checks and the
goal, in rank order, with their proxy settle motion, margins and truth verdict. A rule claims
a scene feasible with its first candidate that the rule accepts; this prints, per rule, the
claims, how many are truly valid, the precision, valid claims per scene, and the precision
per seed. With the current rule it reproduces `rearrange eval --suite default` (session 11:
the proxy settle and, where the CSV has the `known_mm` column, the known-shape settle, both
within 6 mm and 4°).

    cargo run --release --example candidate_risk -- 200 7000000 SEED > risk-SEED.csv
    python3 scripts/claim_rules.py [--scenes 200] risk-0.csv risk-1.csv risk-2.csv

Where the CSVs have a `round` column (session 13: each episode planned in two independent
rounds), a rule claims from round 0 and, with `retry`, from round 1 where round 0 has no
candidate the rule accepts, as the planner's retry does (`PlanConfig::retry_rounds`).
"""
import csv,collections,sys
args=sys.argv[1:]
# Scenes per CSV (scenes without a passing candidate have no rows): `--scenes N`, default 200.
SCENES=200
if args[:1]==['--scenes']:
  SCENES=int(args[1]); args=args[2:]
files=args
def load(f):
  """Candidates per scene, per round, in rank order: {scene: [round 0 rows, round 1 rows]}."""
  by=collections.OrderedDict()
  for r in csv.DictReader(open(f)):
    rounds=by.setdefault(r['seed'],[[],[]])
    rounds[int(r.get('round','0'))].append(r)
  for rounds in by.values():
    for l in rounds: l.sort(key=lambda r:int(r['rank']))
  return by
data=[load(f) for f in files]
def sim(by,mm=6,deg=4,known=(3,2),margin=None,clear=None,accept=None,retry=True):
  """(claims, truly valid claims) when a scene is claimed with its first candidate whose proxy
  settle moved at most `mm` and `deg` (default: physics::settle's 6 mm and 4°), whose
  known-shape settle moved at most `known` (mm, deg; None: not required; default: its 3 mm
  and 2°) and that passes the rule; with `retry` (default), from the retry round where the
  first round has none."""
  def known_ok(r):
    return known is None or 'known_mm' not in r or (float(r['known_mm'])<=known[0] and float(r['known_deg'])<=known[1])
  def accepted(l):
    return [r for r in l if float(r['settle_mm'])<=mm and float(r['settle_deg'])<=deg and known_ok(r)
       and (margin is None or float(r['min_stab_mm'])>=margin) and (clear is None or float(r['min_clear_mm'])>=clear)
       and (accept is None or accept(r))]
  claims=valid=0
  for rounds in by.values():
    c=accepted(rounds[0]) or (accepted(rounds[1]) if retry else [])
    if c:
      claims+=1; valid+= c[0]['true_valid']=='1'
  return claims,valid
def row(name,**kw):
  per=[sim(by,**kw) for by in data]
  C=sum(c for c,v in per); V=sum(v for c,v in per)
  print(f"| {name} | {C} | {V} | {100*V/C:.1f}% | {100*V/(SCENES*len(data)):.1f}% | "+" / ".join(f"{100*v/c:.1f}%" for c,v in per)+" |")
print("| rule | claims | valid | precision | valid claims / scenes | per seed |")
print("|---|---|---|---|---|---|")
row("current (proxy settle 6 mm, 4°; known-shape settle 3 mm, 2°; retry round)")
row("current, first round only",retry=False)
row("session 12 rule (known-shape settle 6 mm, 4°)",known=(6,4))
row("session 12 rule, first round only",known=(6,4),retry=False)
row("proxy settle only (session 10)",known=None)
for k in [(10,5),(4,3),(2,1)]:
  row(f"known-shape settle {k[0]} mm, {k[1]}°",known=k)
for m in [10,15,20,25,30]:
  row(f"+ every moved object's stability margin ≥ {m} mm",margin=m)
for c in [10,20]:
  row(f"+ clearance ≥ {c} mm",clear=c)
row("settle 3 mm, 2°",mm=3,deg=2)
row("+ every moved object on the face it was seen standing on", accept=lambda r: r['turned']=='0')
row("+ no moved object resting on a side the camera never saw", accept=lambda r: r['unseen']=='0')
row("+ no moved object stacked on another object", accept=lambda r: r['stacked']=='0')
