"""The CPU rasteriser against gsplat 1.5.3's own PyTorch reference (projection, SH) and a per-pixel loop.

gsplat's reference compositing (`accumulate`) needs nerfacc's CUDA ops, so compositing is checked against
`_reference_render` below: gsplat's reference projection, then every pixel walks the visible Gaussians
nearest first with gsplat's rules (alpha = min(0.999, o exp(-sigma)), skip below 1/255, stop before the
transmittance would reach 1e-4). Small images, float64, fixed seeds.
"""

from __future__ import annotations

import math

import pytest
import torch

torch_impl = pytest.importorskip(
    "gsplat.cuda._torch_impl", reason="gsplat is not installed (pip install 'pivot-testbed[gsplat]')"
)

from pivot_testbed.bench.methods.gsplat._sh import sh_colors  # noqa: E402
from pivot_testbed.bench.methods.gsplat.rasterize_cpu import rasterization  # noqa: E402

WIDTH, HEIGHT = 24, 16
DTYPE = torch.float64


def _scene(seed: int, n: int = 20, n_cameras: int = 1) -> dict[str, torch.Tensor]:
    """Gaussians 2-4 m in front of cameras near the origin looking down +z, a few pixels wide each."""
    generator = torch.Generator().manual_seed(seed)

    def rand(*shape: int) -> torch.Tensor:
        return torch.rand(*shape, generator=generator, dtype=DTYPE)

    means = torch.stack([rand(n) * 1.6 - 0.8, rand(n) * 1.0 - 0.5, rand(n) * 2.0 + 2.0], dim=-1)
    viewmats = torch.eye(4, dtype=DTYPE).repeat(n_cameras, 1, 1)
    for c in range(1, n_cameras):
        angle = 0.1 * c
        viewmats[c, :3, :3] = torch.tensor(
            [[math.cos(angle), 0.0, -math.sin(angle)], [0.0, 1.0, 0.0], [math.sin(angle), 0.0, math.cos(angle)]],
            dtype=DTYPE,
        )
        viewmats[c, :3, 3] = torch.tensor([0.2 * c, -0.1 * c, 0.3 * c], dtype=DTYPE)
    Ks = torch.tensor([[22.0, 0.0, 12.3], [0.0, 21.0, 7.8], [0.0, 0.0, 1.0]], dtype=DTYPE).repeat(n_cameras, 1, 1)
    return {
        "means": means,
        "quats": torch.randn(n, 4, generator=generator, dtype=DTYPE),
        "scales": rand(n, 3) * 0.12 + 0.03,
        "opacities": rand(n) * 0.9 + 0.05,
        "colors": rand(n, 3),
        "viewmats": viewmats,
        "Ks": Ks,
    }


def _reference_render(
    scene: dict[str, torch.Tensor],
    antialiased: bool = False,
    backgrounds: torch.Tensor | None = None,
    sh_degree: int | None = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, int]:
    """gsplat's reference projection, then a plain loop over pixels and Gaussians.

    Returns (images, alphas, means2d, how many pixels stopped at the 1e-4 transmittance cut-off).
    """
    covars, _ = torch_impl._quat_scale_to_covar_preci(scene["quats"], scene["scales"], compute_preci=False)
    radii, means2d, depths, conics, compensations = torch_impl._fully_fused_projection(
        scene["means"], covars, scene["viewmats"], scene["Ks"], WIDTH, HEIGHT, calc_compensations=antialiased
    )
    opacities = scene["opacities"][None].expand_as(depths)
    if compensations is not None:
        opacities = opacities * compensations
    if sh_degree is None:
        colors = scene["colors"][None].expand(len(depths), -1, -1)
    else:
        centers = torch.linalg.inv(scene["viewmats"])[:, :3, 3]
        dirs = scene["means"][None] - centers[:, None]
        coeffs = scene["colors"][None].expand(len(depths), -1, -1, -1)
        colors = torch.clamp_min(torch_impl._spherical_harmonics(sh_degree, dirs, coeffs) + 0.5, 0.0)
    images, alphas, n_stopped = [], [], 0
    for c in range(len(depths)):
        visible = torch.nonzero((radii[c] > 0).all(dim=-1)).squeeze(1)
        visible = visible[torch.argsort(depths[c, visible])]
        pixels, pixel_alphas = [], []
        for row in range(HEIGHT):
            for column in range(WIDTH):
                color = torch.zeros(3, dtype=DTYPE)
                transmittance = torch.ones((), dtype=DTYPE)
                for g in visible.tolist():
                    dx = means2d[c, g, 0] - (column + 0.5)
                    dy = means2d[c, g, 1] - (row + 0.5)
                    a, b, cc = conics[c, g]
                    sigma = 0.5 * (a * dx * dx + cc * dy * dy) + b * dx * dy
                    alpha = torch.clamp(opacities[c, g] * torch.exp(-sigma), max=0.999)
                    if sigma < 0 or alpha < 1.0 / 255.0:
                        continue
                    next_transmittance = transmittance * (1.0 - alpha)
                    if next_transmittance <= 1e-4:
                        n_stopped += 1
                        break
                    color = color + colors[c, g] * alpha * transmittance
                    transmittance = next_transmittance
                if backgrounds is not None:
                    color = color + transmittance * backgrounds[c]
                pixels.append(color)
                pixel_alphas.append(1.0 - transmittance)
        images.append(torch.stack(pixels).reshape(HEIGHT, WIDTH, 3))
        alphas.append(torch.stack(pixel_alphas).reshape(HEIGHT, WIDTH, 1))
    return torch.stack(images), torch.stack(alphas), means2d, n_stopped


def _with_grad(scene: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    return {k: v.clone().requires_grad_(k not in ("viewmats", "Ks")) for k, v in scene.items()}


PARAMETERS = ("means", "quats", "scales", "opacities", "colors")


def _grads(output: torch.Tensor, scene: dict[str, torch.Tensor], weights: torch.Tensor) -> list[torch.Tensor]:
    return list(torch.autograd.grad((output * weights).sum(), [scene[k] for k in PARAMETERS], allow_unused=False))


def _weights(shape: torch.Size, seed: int) -> torch.Tensor:
    return torch.rand(shape, generator=torch.Generator().manual_seed(seed), dtype=DTYPE) - 0.5


@pytest.mark.parametrize("seed", [0, 1])
def test_projection_matches_gsplat_reference(seed: int) -> None:
    scene = _scene(seed, n=40)
    scene["means"][:, :2] *= 3.0  # some fall off the image, some beyond the Jacobian's clamp
    scene = _with_grad(scene)
    _, _, meta = rasterization(**scene, width=WIDTH, height=HEIGHT)
    covars, _ = torch_impl._quat_scale_to_covar_preci(scene["quats"], scene["scales"], compute_preci=False)
    ref_radii, ref_means2d, ref_depths, ref_conics, _ = torch_impl._fully_fused_projection(
        scene["means"], covars, scene["viewmats"], scene["Ks"], WIDTH, HEIGHT
    )
    visible = (meta["radii"] > 0).all(dim=-1)
    assert 10 < int(visible.sum()) < 40  # some Gaussians fall off the image
    assert bool(((ref_radii > 0).all(dim=-1) | ~visible).all())
    torch.testing.assert_close(meta["means2d"][visible], ref_means2d[visible])
    torch.testing.assert_close(meta["conics"][visible], ref_conics[visible])
    torch.testing.assert_close(meta["depths"][visible], ref_depths[visible])
    # gsplat's CUDA box: ceil(min(3.33, sqrt(2 ln(255 o))) sqrt(var)) per axis, var of the blurred covariance
    variances = (
        torch.stack([ref_conics[..., 2], ref_conics[..., 0]], dim=-1)
        / (ref_conics[..., 0] * ref_conics[..., 2] - ref_conics[..., 1] ** 2)[..., None]
    )
    extent = torch.clamp(torch.sqrt(2.0 * torch.log(255.0 * scene["opacities"].detach())), max=3.33)
    expected = torch.ceil(extent[None, :, None] * torch.sqrt(variances.detach())).to(torch.int32)
    assert torch.equal(meta["radii"][visible], expected[visible])
    assert meta["radii"].dtype == torch.int32 and meta["radii"].shape == (1, 40, 2)

    weights_m, weights_c = _weights(ref_means2d.shape, 7), _weights(ref_conics.shape, 8)
    mask = visible[..., None]
    mine = (meta["means2d"] * weights_m * mask).sum() + (meta["conics"] * weights_c * mask).sum()
    theirs = (ref_means2d * weights_m * mask).sum() + (ref_conics * weights_c * mask).sum()
    for name in ("means", "quats", "scales"):
        (g_mine,) = torch.autograd.grad(mine, scene[name], retain_graph=True)
        (g_ref,) = torch.autograd.grad(theirs, scene[name], retain_graph=True)
        torch.testing.assert_close(g_mine, g_ref, msg=name)


@pytest.mark.parametrize("degree", [0, 1, 2, 3])
def test_spherical_harmonics_match_gsplat_reference(degree: int) -> None:
    generator = torch.Generator().manual_seed(degree)
    dirs = torch.randn(50, 3, generator=generator, dtype=DTYPE, requires_grad=True)
    coeffs = torch.randn(50, 16, 3, generator=generator, dtype=DTYPE, requires_grad=True)
    mine = sh_colors(degree, dirs, coeffs)
    theirs = torch_impl._spherical_harmonics(degree, dirs, coeffs)
    torch.testing.assert_close(mine, theirs)
    weights = _weights(mine.shape, 3)
    for tensor in (dirs, coeffs) if degree > 0 else (coeffs,):  # degree 0 does not depend on the direction
        (g_mine,) = torch.autograd.grad((mine * weights).sum(), tensor, retain_graph=True)
        (g_ref,) = torch.autograd.grad((theirs * weights).sum(), tensor, retain_graph=True)
        torch.testing.assert_close(g_mine, g_ref)


@pytest.mark.parametrize(
    ("seed", "rasterize_mode", "with_background", "backend"),
    [
        (0, "classic", False, "compiled"),
        (1, "classic", True, "compiled"),
        (2, "antialiased", True, "compiled"),
        (0, "classic", False, "torch"),
        (2, "antialiased", True, "torch"),
    ],
)
def test_images_and_gradients_match_a_per_pixel_loop(
    seed: int, rasterize_mode: str, with_background: bool, backend: str
) -> None:
    scene = _scene(seed, n=30)
    scene["means"][:, :2] *= 0.6  # crowded in the middle: pixels there reach the cut-off; the borders stay empty
    scene["scales"] *= 2.0
    scene["opacities"] = scene["opacities"] * 0.1 + 0.9
    scene["opacities"][:4] = 0.9995  # alpha clamped at 0.999 near their centres
    scene = _with_grad(scene)
    backgrounds = torch.tensor([[0.2, 0.5, 0.9]], dtype=DTYPE, requires_grad=True) if with_background else None
    image, alpha, meta = rasterization(
        **scene, width=WIDTH, height=HEIGHT, backgrounds=backgrounds, rasterize_mode=rasterize_mode, backend=backend
    )
    meta["means2d"].retain_grad()
    ref_image, ref_alpha, ref_means2d, n_stopped = _reference_render(
        scene, antialiased=rasterize_mode == "antialiased", backgrounds=backgrounds
    )
    assert image.shape == (1, HEIGHT, WIDTH, 3) and alpha.shape == (1, HEIGHT, WIDTH, 1)
    assert n_stopped > 10 and float(alpha.detach().min()) < 0.05  # cut-off pixels and empty pixels both occur
    torch.testing.assert_close(image, ref_image)
    torch.testing.assert_close(alpha, ref_alpha)

    weights, weights_alpha = _weights(image.shape, seed + 10), _weights(alpha.shape, seed + 20)
    names = [*PARAMETERS, *(["backgrounds"] if backgrounds is not None else []), "means2d"]
    inputs = [scene[k] for k in PARAMETERS] + ([backgrounds] if backgrounds is not None else [])
    loss = (image * weights).sum() + (alpha * weights_alpha).sum()
    ref_loss = (ref_image * weights).sum() + (ref_alpha * weights_alpha).sum()
    grads = torch.autograd.grad(loss, [*inputs, meta["means2d"]], retain_graph=True)
    ref_grads = torch.autograd.grad(ref_loss, [*inputs, ref_means2d])
    for name, mine, theirs in zip(names, grads, ref_grads, strict=True):
        assert float(theirs.abs().max()) > 0, name
        torch.testing.assert_close(mine, theirs, msg=name)


def test_sh_colours_and_several_cameras_match_the_loop_and_single_calls() -> None:
    """Also the gradient to the poses (camera refinement), through the projection and the SH view directions."""
    scene = _with_grad(_scene(3, n_cameras=3))
    scene["viewmats"].requires_grad_(True)
    generator = torch.Generator().manual_seed(3)
    scene["colors"] = (torch.randn(20, 16, 3, generator=generator, dtype=DTYPE) * 0.3).requires_grad_(True)
    image, alpha, meta = rasterization(**scene, width=WIDTH, height=HEIGHT, sh_degree=3)
    ref_image, ref_alpha, _, _ = _reference_render(scene, sh_degree=3)
    torch.testing.assert_close(image, ref_image)
    torch.testing.assert_close(alpha, ref_alpha)
    assert meta["n_cameras"] == 3 and meta["means2d"].shape == (3, 20, 2)
    weights = _weights(image.shape, 5)
    inputs = [scene[k] for k in (*PARAMETERS, "viewmats")]
    grads = torch.autograd.grad((image * weights).sum(), inputs, retain_graph=True)
    ref_grads = torch.autograd.grad((ref_image * weights).sum(), inputs)
    assert float(ref_grads[-1][:, :3].abs().min()) > 0  # every pose entry matters
    torch.testing.assert_close(grads, ref_grads)
    for c in range(3):
        single = {**scene, "viewmats": scene["viewmats"][c : c + 1], "Ks": scene["Ks"][c : c + 1]}
        one, _, _ = rasterization(**single, width=WIDTH, height=HEIGHT, sh_degree=3)
        torch.testing.assert_close(one[0], image[c])


def test_backends_and_fragment_budgets_give_the_same_images_and_gradients() -> None:
    """The compiled loops, and the PyTorch fragment runs in one band or many, on a larger crowded scene."""
    scene = _scene(4, n=400, n_cameras=2)
    scene["means"][:, :2] *= 0.8
    scene = _with_grad(scene)
    width, height = 61, 37  # not multiples of the 16-pixel tiles
    scene["Ks"][:, :2] *= 2.5
    weights = _weights(torch.Size([2, height, width, 3]), 6)
    results = []
    for backend, budget in (("compiled", 1 << 20), ("torch", 1 << 20), ("torch", 500)):
        image, alpha, _ = rasterization(**scene, width=width, height=height, fragment_budget=budget, backend=backend)
        results.append((image, alpha, _grads(image + alpha, scene, weights)))
    assert float(results[0][1].detach().max()) > 0.999  # some pixels reach the cut-off
    for other in results[1:]:
        torch.testing.assert_close(results[0][0], other[0])
        torch.testing.assert_close(results[0][1], other[1])
        torch.testing.assert_close(results[0][2], other[2])


def test_culled_gaussians_change_nothing_and_get_finite_zero_gradients() -> None:
    scene = _scene(5, n=10)
    extra = {
        "means": torch.tensor([[0.0, 0.0, -2.0], [0.0, 0.0, 0.005], [30.0, 0.0, 3.0], [0.0, 0.0, 500.0]], dtype=DTYPE),
        "quats": torch.tensor([[1.0, 0.0, 0.0, 0.0]], dtype=DTYPE).repeat(4, 1),
        "scales": torch.full((4, 3), 0.1, dtype=DTYPE),
        "opacities": torch.full((4,), 0.9, dtype=DTYPE),
        "colors": torch.ones(4, 3, dtype=DTYPE),
    }
    # behind the camera, nearer than near_plane, off the image, beyond far_plane
    joined = _with_grad({k: torch.cat([v, extra[k]]) if k in extra else v for k, v in scene.items()})
    image, alpha, meta = rasterization(**joined, width=WIDTH, height=HEIGHT, far_plane=100.0)
    alone, alone_alpha, _ = rasterization(**scene, width=WIDTH, height=HEIGHT)
    torch.testing.assert_close(image, alone)
    torch.testing.assert_close(alpha, alone_alpha)
    assert bool((meta["radii"][0, 10:] == 0).all())
    grads = _grads(image, joined, _weights(image.shape, 1))
    for name, grad in zip(PARAMETERS, grads, strict=True):
        assert bool(torch.isfinite(grad).all()), name
        assert bool((grad[10:] == 0).all()), name


def test_empty_scene_renders_the_background() -> None:
    background = torch.tensor([[0.1, 0.2, 0.3], [0.7, 0.6, 0.5]])
    empty = {k: v[:0].float() if k not in ("viewmats", "Ks") else v.float() for k, v in _scene(0, n_cameras=2).items()}
    image, alpha, meta = rasterization(**empty, width=WIDTH, height=HEIGHT, backgrounds=background)
    assert torch.equal(image, background[:, None, None, :].expand(2, HEIGHT, WIDTH, 3))
    assert torch.equal(alpha, torch.zeros(2, HEIGHT, WIDTH, 1))
    assert meta["radii"].shape == (2, 0, 2)


@pytest.mark.parametrize("backend", ["compiled", "torch"])
def test_expected_depth_and_absgrad(backend: str) -> None:
    scene = _with_grad(_scene(6))
    image, alpha, meta = rasterization(
        **scene, width=WIDTH, height=HEIGHT, render_mode="RGB+ED", absgrad=True, backend=backend
    )
    rgb, _, _ = rasterization(**scene, width=WIDTH, height=HEIGHT)
    depth_only, _, _ = rasterization(**scene, width=WIDTH, height=HEIGHT, render_mode="D")
    torch.testing.assert_close(image[..., :3], rgb)
    torch.testing.assert_close(image[..., 3:], depth_only / alpha.clamp(min=1e-10))
    covered = alpha[..., 0] > 0.5
    depths = meta["depths"][(meta["radii"] > 0).all(dim=-1)]
    assert bool((image[..., 3][covered] >= depths.min() - 1e-9).all())
    assert bool((image[..., 3][covered] <= depths.max() + 1e-9).all())
    meta["means2d"].retain_grad()
    (image[..., :3] * _weights(rgb.shape, 2)).sum().backward()
    grad, absgrad = meta["means2d"].grad, meta["means2d"].absgrad
    assert absgrad.shape == grad.shape == (1, 20, 2)
    assert bool((absgrad >= grad.abs() - 1e-12).all()) and float((absgrad - grad.abs()).max()) > 1e-6


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"packed": True}, "packed"),
        ({"quats": torch.zeros(3, 4)}, "quats"),
        ({"colors": torch.zeros(20, 4, 3), "sh_degree": 2}, "colors"),
        ({"Ks": torch.zeros(2, 3, 3)}, "Ks"),
        ({"render_mode": "RGBD"}, "render_mode"),
        ({"backgrounds": torch.zeros(1, 4)}, "backgrounds"),
        ({"backend": "cuda"}, "backend"),
    ],
)
def test_bad_input_is_a_clear_error(change: dict[str, object], message: str) -> None:
    scene = {k: v.float() for k, v in _scene(0).items()}
    with pytest.raises(ValueError, match=message):
        rasterization(**{**scene, "width": WIDTH, "height": HEIGHT, **change})  # type: ignore[arg-type]


@pytest.mark.parametrize("sh_degree", [None, 2])
def test_per_camera_colours_equal_single_camera_calls(sh_degree: int | None) -> None:
    scene = _scene(7, n_cameras=2)
    generator = torch.Generator().manual_seed(7)
    shape = (2, 20, 3) if sh_degree is None else (2, 20, 9, 3)
    per_camera = torch.rand(shape, generator=generator, dtype=DTYPE)
    images, _, _ = rasterization(**{**scene, "colors": per_camera}, width=WIDTH, height=HEIGHT, sh_degree=sh_degree)
    for c in range(2):
        single = {**scene, "viewmats": scene["viewmats"][c : c + 1], "Ks": scene["Ks"][c : c + 1]}
        single["colors"] = per_camera[c]
        image, _, _ = rasterization(**single, width=WIDTH, height=HEIGHT, sh_degree=sh_degree)
        torch.testing.assert_close(images[c], image[0])
    assert not torch.allclose(images[0], images[1])


@pytest.mark.parametrize("absgrad", [False, True])
def test_gsplat_default_strategy_reads_the_meta(absgrad: bool) -> None:
    """gsplat's densification statistics (unpacked mode) from this rasteriser's `meta` and gradients."""
    from gsplat.strategy import DefaultStrategy

    scene = _scene(8, n=40)
    scene["means"][:, :2] *= 3.0  # some Gaussians off the image: they must not be counted
    params = torch.nn.ParameterDict({k: torch.nn.Parameter(scene[k].float()) for k in PARAMETERS})
    optimizers = {k: torch.optim.Adam([{"params": v, "lr": 1e-3, "name": k}]) for k, v in params.items()}
    strategy = DefaultStrategy(absgrad=absgrad, refine_start_iter=100)
    state = strategy.initialize_state()
    cameras = {"viewmats": scene["viewmats"].float(), "Ks": scene["Ks"].float()}
    image, _, meta = rasterization(**params, **cameras, width=WIDTH, height=HEIGHT, absgrad=absgrad)
    strategy.step_pre_backward(params, optimizers, state, 0, meta)
    (image - 0.5).abs().mean().backward()
    strategy.step_post_backward(params, optimizers, state, 0, meta, packed=False)
    visible = (meta["radii"][0] > 0).all(dim=-1)
    assert 5 < int(visible.sum()) < 40
    assert torch.equal(state["count"], visible.float())
    assert bool((state["grad2d"][~visible] == 0).all())
    assert int((state["grad2d"][visible] > 0).sum()) > 0.8 * int(visible.sum())  # all but the hidden ones
