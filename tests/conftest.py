import jax

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")

import hydrajax  # noqa: E402,F401  (sets float64 for the package)
