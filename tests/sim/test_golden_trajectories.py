"""Golden trajectories: the same seed gives the same episode, byte for byte, across refactors.

For each family (and `mixed`) at 15/20/25 m/s and a few seeds, fixed action sequences (seeded
random actions, 70% of them keep; brake throughout, which lets the follower close in; and, on
seed 3, the escape `pipeline.sim.search.find_escape` found, a full 100-step episode), stopping
when the episode ends, are run through
`gymnasium.make("CrashImminent-v0", config={"family": ..., "speed": ...})`; the SHA-256 of every
observation's bytes plus `info["family"]` and `info["collision"]` per step is compared with the
digest recorded below. Recorded on main at fd8e046, before the scenario-family registry.

A deliberate behaviour change (e.g. new vehicle physics in `pipeline/sim/dynamics.py`) changes
these digests: re-record them with `PYTHONPATH=. python tests/sim/test_golden_trajectories.py`
(prints the table) and say why in the commit; the escapes then need finding again, they may crash.
A physics change may land from another branch: the digests are then re-recorded at merge time, on
the merged code. A refactor must leave them unchanged.
"""

from __future__ import annotations

import hashlib

import gymnasium
import numpy as np
import pytest

import pipeline  # noqa: F401  (registers CrashImminent-v0)

STEPS = 100
KEEP, BRAKE = 4, 1  # pipeline.sim.actions: 3 * longitudinal + lateral
ESCAPES = {  # (family, speed) -> the actions find_escape found on seed 3 (each episode a success)
    ("side_left", 15): "2222200000666661111144444222224444444444444444444444444444444444444444444444444444444444444444444444",
    ("side_left", 20): "1111122222333333333322222333332222255555444443333344444444444444444444444444444444444444444444444444",
    ("side_left", 25): "1111122222666663333300000888880000000000666660000033333000003333355555555550000000000000008888800000",
    ("side_right", 15): "0000022222888881111144444000004444444444444444444444444444444444444444444444444444444444444444444444",
    ("side_right", 20): "1111100000888882222233333222223333344444444444444444444444444444444444444444444444444444444444444444",
    ("side_right", 25): "1111100000888885555522222666660000000000555554444444444444444444444444444444444444444444444444444444",
    ("cut_in", 15): "1111122222666661111144444000002222244444444444444444444444444444444444444444444444444444444444444444",
    ("cut_in", 20): "1111122222666660000044444222228888822222111114444400000000004444444444444444444444444444444444444444",
    ("cut_in", 25): "1111111111777771111144444111111111144444111114444444444444444444444444444444444444444444444444444444",
    ("mixed", 15): "7777777777444441111144444111111111144444444444444444444444444444444444444444444444444444444444444444",
    ("mixed", 20): "7777777777444441111144444111111111144444444444444444444444444444444444444444444444444444444444444444",
    ("mixed", 25): "4444444444444444444444444444444444444444444444444444444444444444444444444444444444444444444444444444",
}
CASES = [
    (family, speed, seed, policy)
    for family in ("side_left", "side_right", "cut_in", "mixed")
    for speed in (15, 20, 25)
    for seed in (0, 1, 7)
    for policy in ("random", "brake")
] + [(family, speed, 3, "escape") for family, speed in sorted(ESCAPES)]


def actions_of(family: str, speed: float, seed: int, policy: str) -> np.ndarray:
    """(STEPS,) int: the fixed action sequence of a case."""
    if policy == "escape":
        return np.array([int(a) for a in ESCAPES[(family, speed)]])
    if policy == "brake":
        return np.full(STEPS, BRAKE)
    rng = np.random.default_rng(1000 + seed)
    return np.where(rng.random(STEPS) < 0.7, KEEP, rng.integers(9, size=STEPS))


def trajectory_digest(family: str, speed: float, seed: int, policy: str) -> str:
    """SHA-256 of (obs bytes, family, collision) per step of one episode."""
    env = gymnasium.make("CrashImminent-v0", config={"family": family, "speed": speed})
    actions = actions_of(family, speed, seed, policy)
    obs, info = env.reset(seed=seed)
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(obs, dtype=np.float64).tobytes())
    h.update(repr(info["family"]).encode())
    for action in actions:
        obs, _, terminated, truncated, info = env.step(int(action))
        h.update(np.ascontiguousarray(obs, dtype=np.float64).tobytes())
        h.update(repr((info["family"], info["collision"])).encode())
        if terminated or truncated:
            break
    env.close()
    return h.hexdigest()


# (family, speed, seed, policy) -> digest
GOLDEN = {
    ('side_left', 15, 0, 'random'): 'aec711c056c06437f4c683f2179fd2d101ede4e84b72159bafc89ac2b4315060',
    ('side_left', 15, 0, 'brake'): 'f5615327e1fd47b631dbe9a54867fc435f05545acc385c6888fb7990aefca186',
    ('side_left', 15, 1, 'random'): '3b07e9b8ab22db84eb578bc73efd692c0637b94934be7a7df54512a3d185cafe',
    ('side_left', 15, 1, 'brake'): '9b2beee94e078d2085ca43afa56d6b0c51438bce6530fbcb503042b370ea6cb5',
    ('side_left', 15, 7, 'random'): 'b0a2d2ed72aad7e5e100953643f2e6ab8e593ef8e8bfaa91e338b45bfb11f1c7',
    ('side_left', 15, 7, 'brake'): '91a248f5ee03041e24d633ea7831f74acb08c86c7258ffa9679f1a3715eb1a41',
    ('side_left', 20, 0, 'random'): 'e69cc0e3313cb4089fcca7edb59a275ebe2ce16fbe8076496f97ffba894b6ca3',
    ('side_left', 20, 0, 'brake'): 'dd9a17d30bcf14d6648b86cbbd33d7a02851c23b0a1734ce5183969c5839dcab',
    ('side_left', 20, 1, 'random'): '59570187693e092ac2b1369b8afdc28e2ad84ecd8e8161c8e718e950ee33e481',
    ('side_left', 20, 1, 'brake'): '2b9933b7c93d9c7d417fa36d15c4e6fe2467e359724aa444a8bc5f8c7be9ced4',
    ('side_left', 20, 7, 'random'): 'd3509684cb7a9469ce642f126d2470606b4fb30bf516354a5f469d90d5b415f9',
    ('side_left', 20, 7, 'brake'): '08117923d0f521dc6a037713b7a34d55924a35b821d021efe66720b68a5dadda',
    ('side_left', 25, 0, 'random'): '2b2fb4b779c679e485b81cd105d7fe2a14b9ca4cd6659aef449a62e9726ac067',
    ('side_left', 25, 0, 'brake'): 'b224c1f8ee31fa4f8ca7fb43867daa7f7bd8674d5ffcb28023c3ebf78e7b8cff',
    ('side_left', 25, 1, 'random'): 'f73f1ea39464985636d08f85b54ff9fa1e8762e3cdace93e9b2095169bca06b4',
    ('side_left', 25, 1, 'brake'): '5a5c967365683462a126298679e8e30e428459f191b08963a1be60bca11354a8',
    ('side_left', 25, 7, 'random'): 'b720f2e11fee3c8d4a8d13df6effec1c4bf19720e3d3bd595d16f52abaa5c6a1',
    ('side_left', 25, 7, 'brake'): 'a11cb90b63d2ca18dd4d7b64558c969b5585af304107e68093246f2d4b6ede0b',
    ('side_right', 15, 0, 'random'): 'ef9542d12039a8324eddc5d1a7cdbe73b41940c4e13b0f7e064c38a9af8cabce',
    ('side_right', 15, 0, 'brake'): '400a43233009f1f5ed65a1281d36ac6275994b6c796c71261c61599dca9e4fd6',
    ('side_right', 15, 1, 'random'): '1734f8d54504130c4869f2e1b676c3b2df6b9acf1cc904cd16ac612e4f7ec538',
    ('side_right', 15, 1, 'brake'): 'c7944d6146f9dfced91e3a49df7b8a66ed7c556a2a82b1f509c5ddb681781eda',
    ('side_right', 15, 7, 'random'): 'ad927845921c7ffa5236c4d1218df1f47dffd9e106cf02d581cc4f719715cd32',
    ('side_right', 15, 7, 'brake'): 'af7b3fafee03caa5a4294385371c5199ffe7f7716d594dc672cf1b46f1d05d7e',
    ('side_right', 20, 0, 'random'): '845ef065f2b1a08b061cf2899619b06c2d436555cebf68dc9a69e31d42b5fded',
    ('side_right', 20, 0, 'brake'): '70840eb602ba80b9481e9d3755512c17a81a83156b25dac844c7ace0590df1cc',
    ('side_right', 20, 1, 'random'): 'e8ec03475905f86d27258ca2dc51b37faa8fbdc2b6ac0d21b40132387792f033',
    ('side_right', 20, 1, 'brake'): 'b40e6e82af9db2748cdf4321d731c1eaadd8337ab574cc59452a9d88857e1c0c',
    ('side_right', 20, 7, 'random'): '16714c438fa6f20054151fec613d5b5896fb02bbd85a3d369c19b9c9dd2785a1',
    ('side_right', 20, 7, 'brake'): 'a5043a8c0c2f0cd83d11ccc469622a60a0f36ca61c8bb192397383dcf3735068',
    ('side_right', 25, 0, 'random'): '88b1c86ed23cee35aec6fc437d7514bb94ac1bb7a7b98e570442a1bf3239fd71',
    ('side_right', 25, 0, 'brake'): '269370da2724aaa3399a2db25c97edb96e7e664bd533362a2b308b76abf35e16',
    ('side_right', 25, 1, 'random'): '8755721175ee144c029cb28b46876403296c8ea98a6fbc8cda9ebbfb1bbaf69c',
    ('side_right', 25, 1, 'brake'): '776df82c48e1fdfb1373d92ceb79a3987d883ddde8e4fc61bfc46e97f5412eef',
    ('side_right', 25, 7, 'random'): 'c50ad6018a6b8a8166fe1a27241fc3f7764c07e850171e403d40a17e0673183c',
    ('side_right', 25, 7, 'brake'): '2eb4b37e8d491572ebc8f0fab2565605508d8feb5697d9a21765ca5ad41b4743',
    ('cut_in', 15, 0, 'random'): 'd70c11425f882c572465063f4e3dde53037ad74418791e9b3b8848db0ab648a8',
    ('cut_in', 15, 0, 'brake'): '0302a239965b0fc140c47b5da13a8b372088a67279dbe2429fa85265221e7f64',
    ('cut_in', 15, 1, 'random'): '5f291f799a5e2bf5e726488eec9e1ad1406c2ac731600d926e01a9149a048adf',
    ('cut_in', 15, 1, 'brake'): 'b34a5a9641897f69eeaab43954fe8f17e8ed1f48197a00ca9b0a486bda39bf7f',
    ('cut_in', 15, 7, 'random'): '18f61082396027a6b376e3fe6daca400bf5a03907f64690801d7fcae3d38407e',
    ('cut_in', 15, 7, 'brake'): 'a95d5d4b78dc6975aaf872c63192a89732d4342da25e80eee988d1091e125cab',
    ('cut_in', 20, 0, 'random'): 'ccadd418aebc7650c2cac562dd860324cf185fda93ec8aef59f9dfbf0170abf9',
    ('cut_in', 20, 0, 'brake'): 'a59ffca2b360e599e523877b49608fccf1e0a7ee26f8305613f6592f1c686312',
    ('cut_in', 20, 1, 'random'): '04d54ce89efd05708e22424b25f531145cf5e3cf0d7a0aecce5497fe34e88914',
    ('cut_in', 20, 1, 'brake'): 'b4d685d1eb1028a771f92075d7ddf857f23eac8834d5fdafcff41074aee180f9',
    ('cut_in', 20, 7, 'random'): '076769070195bc10aeea57a6f2c84cb3dc745c2416bd72e7cbd137e1ca6d607b',
    ('cut_in', 20, 7, 'brake'): 'eae57da4508729674fbf66e6813d515eee4cb3af1873dd40f5a6fbd8888b49f1',
    ('cut_in', 25, 0, 'random'): '380ae6cd6eef142b83268bfada2ba93b85ee7d821bf81a837872c4358af0a8d7',
    ('cut_in', 25, 0, 'brake'): '2ad6371a2d3cb5ae1641f86ab611ef782c72a0c186e59fcfbbffa040a1cbc531',
    ('cut_in', 25, 1, 'random'): 'a3c98ee1b5d25cff76f2950858bc29cb6ca2804d521587e0a8d49fe5d263d736',
    ('cut_in', 25, 1, 'brake'): '63707a55a99cb5f3928da15480a8ace8c4f2f02943755204f0dfda92afb8ff77',
    ('cut_in', 25, 7, 'random'): 'cb77e5a28a17a87867d902561373cdc69a27ce2e9dd9e438ec9eba2efc27e96d',
    ('cut_in', 25, 7, 'brake'): 'a744fbc7e581257e99c27b7e2883196ece9140acadbf26adf69eec51494173a0',
    ('mixed', 15, 0, 'random'): 'd021f21be9909a92ea592b35081b347ea9f40dd3c74dd30bafae439742b5204c',
    ('mixed', 15, 0, 'brake'): 'ee33aad22de5e34e30c6b1f1406985b82ca2303da912822e3289e3fed0fe7a45',
    ('mixed', 15, 1, 'random'): '5dc768dc983dc41f2abd696f7149162b6342c92fdc8de68a83c1a14b43ab875b',
    ('mixed', 15, 1, 'brake'): 'c1cab9f4275632a0e6a3c648f8842eaedad0d9daa9376fa24895f7248962411f',
    ('mixed', 15, 7, 'random'): 'bfde82763f4cf15b9b805d1042e28adaeb847ebb9ad5a41962790c1042a7002c',
    ('mixed', 15, 7, 'brake'): 'd13967869714467a7db9c1daf2cabc95749d23d9ac9dbd2ca0d61f3363cb057d',
    ('mixed', 20, 0, 'random'): 'c3cb1f14fd88fec209dff2b2936642790e3ae13c809c5daa1cd934f72635e1af',
    ('mixed', 20, 0, 'brake'): 'aefc7057231a427fcd8189e8258522a21ff4556a15dfaa2942d19ff9c86373de',
    ('mixed', 20, 1, 'random'): '33f17fc95e65c30cdf298e5f16a24963d59d348a69a312261c27e82b628a7ac9',
    ('mixed', 20, 1, 'brake'): '34293ce912d97554c1876073e8b60c0757ae2c09d10ff2564250d735ad7fffe7',
    ('mixed', 20, 7, 'random'): '7c42205b999a76bafb2f7263f30e621aa9a76f2f8b97e14bc9ed85e63171809b',
    ('mixed', 20, 7, 'brake'): '8c3bef555874abbc07c19bfaca761f9ddec5c2d264153d10e1d165ba11a248cd',
    ('mixed', 25, 0, 'random'): 'b609837e95adcc7faa022cd637e1a0164170c36d40e7f8e23be362f0ad97def5',
    ('mixed', 25, 0, 'brake'): '6c6086f4c058605aedf729d789efe9a95f03202f2ca2015a1322a8f436beae12',
    ('mixed', 25, 1, 'random'): '369eb50db5bf6f53fb0f4b4f90a62168267408e991ce693bac428f1c8efbea8f',
    ('mixed', 25, 1, 'brake'): 'd97908aefef4af80aef70f80311487d18b8081294de06c39fae0fd61ac3006b1',
    ('mixed', 25, 7, 'random'): '52e947aa357ff83f87679d29c8562ff18fba6535caf99c5e10da335f934abef8',
    ('mixed', 25, 7, 'brake'): '80ea09c8f0a706d6f8d2e998a02e262f6380597d2afbf75798252ef5fd9745aa',
    ('cut_in', 15, 3, 'escape'): '5a8835c9989b386f7673fa116ac3a0868fc5fff05f3e18c736ade3a4e191cc19',
    ('cut_in', 20, 3, 'escape'): '239848d1a8bc90ee6ac0ea61f070dcfecd05d4699582ab73df4a8c28d1e6b9f7',
    ('cut_in', 25, 3, 'escape'): 'd7201933c978f7aa404f27794eb5bd9f5040530cc979a908506ab88180afd5c7',
    ('mixed', 15, 3, 'escape'): '66a1bcc8c70777f96539950718481752f0e55535351721da1dc7a3e48d1a47da',
    ('mixed', 20, 3, 'escape'): 'ebe585c3b81119faf23eab1dfb72100aacbc2b40146a434efdd8c1cf3b718390',
    ('mixed', 25, 3, 'escape'): '9a18cd9337031f24455f0f61b0895db250ff4ae68b72aced63ad93e872344062',
    ('side_left', 15, 3, 'escape'): '73bce99dfffef7725de504ae119d7887a0fb77806077e7104f09530b3e25a137',
    ('side_left', 20, 3, 'escape'): 'cd77ba89fd1202bae8449e5f901d9335d23969072bc9e1dff86a4a21a3713e5b',
    ('side_left', 25, 3, 'escape'): '9d53c8d3aa7c0215ac48c01d3986f2a4301dbc605eb13e286bee6b151b2bb132',
    ('side_right', 15, 3, 'escape'): '7c8bc034b30e3f8cfd91673781e321638d6b6b96b4f5831071a0a948e9fb279a',
    ('side_right', 20, 3, 'escape'): '9032da35b2465a42b9c4326be76af1630017229f4b497256e44f94bcd679f310',
    ('side_right', 25, 3, 'escape'): '81bce47cfbe2fbaedc16a428b9875c9b23657570d27474f0eacaad5c6a3f5e6f',
}


@pytest.mark.parametrize("family, speed, seed, policy", CASES)
def test_trajectory_matches_the_recorded_digest(family, speed, seed, policy):
    assert trajectory_digest(family, speed, seed, policy) == GOLDEN[(family, speed, seed, policy)]


def test_the_escapes_are_full_successful_episodes():
    for family, speed in ESCAPES:
        env = gymnasium.make("CrashImminent-v0", config={"family": family, "speed": speed})
        env.reset(seed=3)
        for action in actions_of(family, speed, 3, "escape"):
            _, _, terminated, truncated, info = env.step(int(action))
            if terminated or truncated:
                break
        assert truncated and info["success"], (family, speed)


if __name__ == "__main__":  # re-record: prints the GOLDEN table to paste above
    print("GOLDEN = {")
    for case in CASES:
        print(f"    {case!r}: {trajectory_digest(*case)!r},")
    print("}")
