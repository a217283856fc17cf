# The realistic synthetic world (docs/synthetic.md, "The realistic world"): the demo recipe with every
# realism switch on: terrain (grades, crests, sags, crowned roads; the ego follows it), cast shadows,
# worn road surfaces, per-scene weather and light (clear, overcast, rain, dusk, night), 2.5x traffic
# with pedestrians at the crossings, and body pitch / roll from braking and turning. The world for
# new experiments; `synthetic-demo` keeps the flat world so its records stay valid.
base: synthetic-demo.yaml
name: synthetic-real
data:
  synthetic:
    realism: {terrain: true, shadows: true, surface: true, weather: true, traffic: true, dynamics: true}
