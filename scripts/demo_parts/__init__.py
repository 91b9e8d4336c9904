"""Parts of the demo scene, one per KeyAnim feature: each has build(demo: DemoContext)."""
