"""Golden trajectories: the same seed gives the same episode, byte for byte, across refactors.

For each family (and `mixed`) at 15/20/25 m/s and a few seeds, fixed action sequences (seeded
random actions, 70% of them keep; brake throughout, which lets the follower close in; and, on
seed 3, the escape `pipeline.planning.search.find_escape` found, a full 100-step episode), stopping
when the episode ends, are run through
`gymnasium.make("CrashImminent-v0", config={"family": ..., "speed": ...})`; the SHA-256 of every
step's true state (`state_matrix()`, rows by vehicle id: what the physics did, whatever the sensor
reports or in which order) plus `info["family"]` and `info["collision"]` is compared with the
digest recorded below.

A deliberate behaviour change (e.g. new vehicle physics in `pipeline/sim/dynamics.py`) changes
these digests: re-record them with `PYTHONPATH=. python tests/sim/test_golden_trajectories.py`
(prints the table) and say why in the commit; the escapes then need finding again, they may crash.
Digests are recorded on the code they describe; a refactor must leave them unchanged.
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
    ('side_left', 15): '2222200000666661111122222666662222244444444444444444444444444444444444444444444444444444444444444444',
    ('side_left', 20): '1111122222333334444433333222224444444444444444444444444444444444444444444444444444444444444444444444',
    ('side_left', 25): '1111122222666663333300000333333333300000222221111111111555554444444444444444444444444444444444444444',
    ('side_right', 15): '0000022222888881111100000888880000044444444444444444444444444444444444444444444444444444444444444444',
    ('side_right', 20): '1111100000555554444455555000004444444444444444444444444444444444444444444444444444444444444444444444',
    ('side_right', 25): '1111100000888885555522222444443333322222000001111100000444444444444444444444444444444444444444444444',
    ('cut_in', 15): '0000022222888884444422222111116666688888444441111111111111110000000000444444444444444444444444444444',
    ('cut_in', 20): '0000088888222222222233333000004444444444444444444444444444444444444444444444444444444444444444444444',
    ('cut_in', 25): '1111111111777771111144444111114444411111111114444444444444444444444444444444444444444444444444444444',
    ('mixed', 15): '8888866666333338888877777444444444444444444444444444444444444444444444444444444444444444444444444444',
    ('mixed', 20): '7777777777777777777744444444444444444444444444444444444444444444444444444444444444444444444444444444',
    ('mixed', 25): '7777777777777777777744444444444444444444444444444444444444444444444444444444444444444444444444444444',
}
CASES = [
    (family, speed, seed, policy)
    for family in ("side_left", "side_right", "cut_in", "lead_brake", "drift", "double", "mixed")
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
    """SHA-256 of (true state bytes, family, collision) per step of one episode."""
    env = gymnasium.make("CrashImminent-v0", config={"family": family, "speed": speed})
    actions = actions_of(family, speed, seed, policy)
    _, info = env.reset(seed=seed)
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(env.unwrapped.state_matrix(), dtype=np.float64).tobytes())
    h.update(repr(info["family"]).encode())
    for action in actions:
        _, _, terminated, truncated, info = env.step(int(action))
        h.update(np.ascontiguousarray(env.unwrapped.state_matrix(), dtype=np.float64).tobytes())
        h.update(repr((info["family"], info["collision"])).encode())
        if terminated or truncated:
            break
    env.close()
    return h.hexdigest()


# (family, speed, seed, policy) -> digest
GOLDEN = {
    ('side_left', 15, 0, 'random'): 'b663f36f7cbbeba6289770271cb8e3236f5404014ee0813b90866e23734a2b2c',
    ('side_left', 15, 0, 'brake'): 'ad18f69ee7de442feab5ab30cd8dab8aa87769044adda35dda7a6c4880ac099b',
    ('side_left', 15, 1, 'random'): '233f2be66478e0cf480a887d707d5cb62523a2ee9d197b2703dac685eae07224',
    ('side_left', 15, 1, 'brake'): '9197f522fc593b082217e0b29964698ad93762b42421489ebd34b463bff14c84',
    ('side_left', 15, 7, 'random'): '3283fcc2d574b24a5229396dcd4e60c024d48fa728d89f19a328f2376e96d01d',
    ('side_left', 15, 7, 'brake'): '33c15c2e25459bb2157ac6678d3397acd02699b26501236b724fb4c4e273f288',
    ('side_left', 20, 0, 'random'): '96ff8652d6f4e6885b0b699bff22918587755478a76c4d41fa1e6618e94902e8',
    ('side_left', 20, 0, 'brake'): 'b5e95670d905c50e5bc4091cb16a860de1314ccf2a0a7131cf25daf3a20e6442',
    ('side_left', 20, 1, 'random'): 'ee73e5bb3e571126eadf437ae451f2beee55d7d16dcbfc32cb9aa6f1cc305499',
    ('side_left', 20, 1, 'brake'): '81a3c29d6369b813c88028f514882239c0010af13ac4886eab74de2e11e15b07',
    ('side_left', 20, 7, 'random'): '9cf30c1cf5bc4e7991b0adfbdfd720d56f9585a9b110c7c3a970f6616f6d5a4b',
    ('side_left', 20, 7, 'brake'): '1d87b1ce9c6b23b111e45216c3cbd8331d1e1e45306af1f5aff74905952cf7c5',
    ('side_left', 25, 0, 'random'): '8f9ca991b0980672c818301967e1500ef6acac35a563f63b0f7bfabc8447dd3b',
    ('side_left', 25, 0, 'brake'): 'b930ae643c879bdc28bda775ba69a47081c82d61d2f0b6d1d882d4a6411f3bfe',
    ('side_left', 25, 1, 'random'): 'ca2e9d2bfe1cdf39a7f3fff681581425c852cf4f9b51bbb2e7ebb02e53df7251',
    ('side_left', 25, 1, 'brake'): '7b6bba60f8b5e76c356502826a559ccadab152750e60621785b427508958ee3a',
    ('side_left', 25, 7, 'random'): '38946bfd9ea41c57687a99a687bf7bd5216364ea790a1629efa732d40e715cbf',
    ('side_left', 25, 7, 'brake'): '4c1c867c60332b3516c8ad24404e0cb78dcc42d42cfca5fd0167af0c6aaa493b',
    ('side_right', 15, 0, 'random'): '4223043cad52745a26d95468aa8f02b9f85942f39e6636b6975aff76c46f139c',
    ('side_right', 15, 0, 'brake'): 'cd8a58923af1c57e90e69f3ff17a6cfff668ce58b05ceb428bce9bab33c33bbd',
    ('side_right', 15, 1, 'random'): '97237cdb18fc2b2b8d1aca235fa769367533e57e34a77c779b57cc74b2b739ec',
    ('side_right', 15, 1, 'brake'): '66b808bce211fb3d0ca08f8263efb1734b4f04b944ae5bda07f8e105c9fc89d7',
    ('side_right', 15, 7, 'random'): '020f75dc3ce890873cde8f3cc6545fb292ec0ef0cb869d2b50b2255aa0df51cc',
    ('side_right', 15, 7, 'brake'): 'c601759350b9da523329cfbe8ce26e48c754da4bfe6d030b7285939a21fb9a78',
    ('side_right', 20, 0, 'random'): 'b2f95badd65406fe9e470d1f9e8e87eb6fff48b01d4b09ac11868cc75371c3ee',
    ('side_right', 20, 0, 'brake'): '17495c9ba6cb0781b74183b58f4d8b1bb23737c0da32998d12d7167c18ba637d',
    ('side_right', 20, 1, 'random'): '6aaa6d0e68396c58b8c70694edee5d275b22d36edd0954d57b0f66eacc1408df',
    ('side_right', 20, 1, 'brake'): 'ae0f35c4ba2734682a656b05e267ea7f032edde37940000a5386624743c9d27e',
    ('side_right', 20, 7, 'random'): 'dc742a647f98663459663f13a0a3fcb015944548e6010f32136beb4063288e85',
    ('side_right', 20, 7, 'brake'): '34770435352d76a5ed0b9760d5d1e24067907754091ad33a943421800fb46b97',
    ('side_right', 25, 0, 'random'): '7c78543e9302f27b49933cce8cd6ca6be92b51b67e23993848e10451e9e682ca',
    ('side_right', 25, 0, 'brake'): '006e1e7ef52bc3f653baaea045da264efb87cd10215739cc75a857e419397c02',
    ('side_right', 25, 1, 'random'): 'fc7164ac34c5124cd4c66490709beb854749949a42bea1face3fa2830fe52f8b',
    ('side_right', 25, 1, 'brake'): '6b12fae2a346c47e672fdcb4356a463b23af16c8e8069ee94a89b29f1fb4df81',
    ('side_right', 25, 7, 'random'): '1363e78c2c115a43d1659c60d4bc45292c6bf65d208502f3155d3bf8a55686b5',
    ('side_right', 25, 7, 'brake'): '618203b9a2a452c31037765ae1ff4c0af6e7f82db16f343bec60c814be22b4fe',
    ('cut_in', 15, 0, 'random'): 'd26a11f2162b08a85542893dbdd9fa707676095679444a7adf33550a193d48ed',
    ('cut_in', 15, 0, 'brake'): 'f4cef1ab8ef80b82fdd51ce62ec7165dea8e0914a46ad17e870d642635097551',
    ('cut_in', 15, 1, 'random'): '91dfaad8256e2c3fe176a1a7d48dfc538c45d3f31fcfe38d56150961a0161cc1',
    ('cut_in', 15, 1, 'brake'): '7445545360c4652dd85bd61fe88732a15360d4b6d8354b7e4f9b4ab79f6b2bec',
    ('cut_in', 15, 7, 'random'): '8996bf06af91ae24362463ae1b4f4f302c63cac58d0d7e81d0449d0befb61372',
    ('cut_in', 15, 7, 'brake'): '38b110b7d74b77957e922eb15532d880834904169433fdf2a1c72bc15edeff46',
    ('cut_in', 20, 0, 'random'): '45eba758a0fbfe859e34b7af97d8c52f3a53fe25e733f0e3677034b87a11bd43',
    ('cut_in', 20, 0, 'brake'): '1369417f0e93244dd7aa75c078b5ad2b974dad33141e221ee87564062f852c67',
    ('cut_in', 20, 1, 'random'): '3d571e18744f5fd94af1686cb6783e2294ce033a81fc41f79f895145dfad2e76',
    ('cut_in', 20, 1, 'brake'): '9321a86e181781a443cd5861248e317e4cf7f286e45b7b9e405706ad9e4ae5c5',
    ('cut_in', 20, 7, 'random'): '564ca7ecd118d3780ed84642846f9f4caf7702c125aed8ea187f41119f4a6e88',
    ('cut_in', 20, 7, 'brake'): '062fac5ccfaa29ebb6774f7adbd476e4161cc0687c4ed25fcfd94127e24a9dac',
    ('cut_in', 25, 0, 'random'): '766f9b14406400a0bd2059d8f69018d45a8b3b305a548d67ae30c4d1864eced9',
    ('cut_in', 25, 0, 'brake'): '4e73b34686e4799052d71690a727f79cef5c011324f22d9729e530987a938fae',
    ('cut_in', 25, 1, 'random'): 'da9b751fc6462ce434f002d49a98607a2b4c8c2ee00cf76b00f8e53f852b2d03',
    ('cut_in', 25, 1, 'brake'): '410eb2db423f465200df4a9e19c88c338d7e1dc09e4dee8b5875c82fec52e82a',
    ('cut_in', 25, 7, 'random'): '53c44905328d6ece18ae6a393b9e342647e50360181bbda94ab93a4ea7402a60',
    ('cut_in', 25, 7, 'brake'): '27a2030ae5c8ec0db2bce5b708dadcf9e0e2449bc7a54bf8837e29df258cbce5',
    ('lead_brake', 15, 0, 'random'): '2722958cc76a0f2b9b5f098aef0db11ed237b03b7f4412c708df03dacaa19c22',
    ('lead_brake', 15, 0, 'brake'): '41de610298b964046c428f38ff64efd888fd6867fe61cd9d4190027a47d41c59',
    ('lead_brake', 15, 1, 'random'): '4459aeb88b4f539b07964db44be292ac625d72a79ed27f24dfb58c22de8e95b9',
    ('lead_brake', 15, 1, 'brake'): 'a7d545224f8d25e6d6ddc649b2db09b284e811e57a389a66c9a38c9d17dfe702',
    ('lead_brake', 15, 7, 'random'): 'd999fcc17d73a385e3cbdd7c6585571515c83a72a94fe4d11027565a31509fb4',
    ('lead_brake', 15, 7, 'brake'): '0024663afbd00a27df2b16c7a1be697e6b8e209ab376f1d7ab1af6efbbcbeb2a',
    ('lead_brake', 20, 0, 'random'): '06e9cb912042287273059ac953b4cb8e64d4468b9350e7745165d6a722881c24',
    ('lead_brake', 20, 0, 'brake'): 'c870767f513228b63c74a13fe9aa5db822e7a5db9ce3e467b40a88da273f1e26',
    ('lead_brake', 20, 1, 'random'): '91d178bb4ce3db144ea35eafa62c5ecf2b9e6d3700c90e195adca35ae3586840',
    ('lead_brake', 20, 1, 'brake'): '71f6b4fc4c4d05ea46f9077f268e7a514efd7639c3e88c58682d1fa4252ef6fd',
    ('lead_brake', 20, 7, 'random'): 'ece16769083700f81c69ad7e815c3397b37672a50d72d6319a774e5e0fc17aa7',
    ('lead_brake', 20, 7, 'brake'): 'a326d01b4e2712eac03ec6f63b8376388093b18032679b5beaa60748817df51f',
    ('lead_brake', 25, 0, 'random'): '3b6005b7b669f25b4fb2d08c2cc9f7f88392b7170a9e62cbc60d767eea5b186a',
    ('lead_brake', 25, 0, 'brake'): '8db7ebf7c359b81186942e91c464aaa78aff78c00a978a40ae9f625e25f639fb',
    ('lead_brake', 25, 1, 'random'): '635d90d9c187a210f8d83caf4b74fc7528108de4abb29f2e73d4adf05af68d54',
    ('lead_brake', 25, 1, 'brake'): '1da17f41840ef603625c19a34d4c8a511c53c317cadf3e2759e7f7b21fc5082d',
    ('lead_brake', 25, 7, 'random'): '07c8ee0e43bb5ddd1f96e7a9b2544ab8d6e633e11fd0ff6079e78cc69e3c74cd',
    ('lead_brake', 25, 7, 'brake'): '6a8aa210040e91d328d6075f9695ad11bdc8eac8e71b8670ff072e19209a3a4e',
    ('drift', 15, 0, 'random'): 'bdd559906adb855721a1bb200600fa9c0cd849ea46b4ab4a846a1bf843e5fd60',
    ('drift', 15, 0, 'brake'): '937f08292698cae457396ca081799443951538ae2835f529ff9d27ad5c3cc82a',
    ('drift', 15, 1, 'random'): '2374d81e0d2a885cc58df9e626cc28aa722ce6083ec044716171b06f08db7247',
    ('drift', 15, 1, 'brake'): 'a7152d02e819da1d95a0641e51c99e18f56bf3b9897bc5c39ed5df6d5605683b',
    ('drift', 15, 7, 'random'): 'b5acde090f562b03ad0efff0c871aded32dd041ca5cc99497f03bedc7ac4b4e2',
    ('drift', 15, 7, 'brake'): '66231789c9d73e0baa40f8f8f051256fb523bfd1807ecab6d916f89a24cc9083',
    ('drift', 20, 0, 'random'): 'b65a94470c3cecd14b5ffc39178be45c77ba3f0ce6538e38572fa9734945bdc5',
    ('drift', 20, 0, 'brake'): '68987a18f4177a0da5ed720ca90cf226a687fec68eec5739485ac30788b80648',
    ('drift', 20, 1, 'random'): 'fe4b9fd2055c246d7d819459715cc089a9fae43123eab9fb77b71f6595694763',
    ('drift', 20, 1, 'brake'): 'f2bf34013b9aa82b4558c35bca8ece8853fc355e3d2df29c499359177f234218',
    ('drift', 20, 7, 'random'): '2e187faa0f15c0659090a3d1a93d21c599ecf80f9c47a05c354eaf9d97514580',
    ('drift', 20, 7, 'brake'): '72985eb4182f1ee19cc3c678d0816b83d49f8901a80925f1bab2fe69f1bd742f',
    ('drift', 25, 0, 'random'): '8e076930743860835b58b1ab098cc91dbfd8e9b36c7a77d89cb273e3bcc4b223',
    ('drift', 25, 0, 'brake'): '71605f2b966918cdb4c8130c7b1e4bfdb73d3cb56b1e060f255ea3ebb3d6c7c1',
    ('drift', 25, 1, 'random'): '74a6448a123475af760ecdcc8ebe6f2636b0e57b771219c85545c10d60f304ba',
    ('drift', 25, 1, 'brake'): '842ebaf960d66c8aa654d789a8a9f3555e2f5141534bf170055d41dc683ef3cd',
    ('drift', 25, 7, 'random'): 'fb7a0170538b88f93dd17695ca16fec10c80db811b09c9f8aa1d2cd1e88e7af5',
    ('drift', 25, 7, 'brake'): 'f323dcb84e2ac12c18cb8ab2a094de998bde2e4ae704fe3ff78e302d3d8ff638',
    ('double', 15, 0, 'random'): 'b302e9f7b1b9ffdc85768cc9dac3bc43c6d2c8e1724412f4e824418bf05745b2',
    ('double', 15, 0, 'brake'): '87490e880c187b88c1217d6b8fb58b3794048b5494e8ed4006cef13fc55a2cc3',
    ('double', 15, 1, 'random'): 'a0806df4708bb5d1267b267fb409393fc77c5adacb8e9e5339a1ab582965a9a1',
    ('double', 15, 1, 'brake'): '59f210cee5adf74d59080c9ce46787b172980b88120e5fbe08e4aac1f073b469',
    ('double', 15, 7, 'random'): '67ffc14e97159efc721fa51f19a5dc439255454996c3eb1a8cde316557af6a2f',
    ('double', 15, 7, 'brake'): 'f09de3864297c6407cac2ad83916a9a7bad421fec773831352f8e01aa5845815',
    ('double', 20, 0, 'random'): '446695ce45dc6920c401e417c7801a5995e2ee3d9d17fcc71f9ddfcc2540647b',
    ('double', 20, 0, 'brake'): 'cdc3fcab2deb7b6ad59745cc596f1c2f5438a8785e6196b7b65500e74def6c4e',
    ('double', 20, 1, 'random'): '58e1e28298d9f1482d44bb47a1113b308f2122f045c624733a869df18db0dc53',
    ('double', 20, 1, 'brake'): '0861d111ff47c01d974eba5c23b19047c32aba76956eeb55dbac38cecd2bccb8',
    ('double', 20, 7, 'random'): '0b09158ccbdbe79a6b3fba795b48b92876d6da4e383a2be1739121a9408e2ba0',
    ('double', 20, 7, 'brake'): '82d7324e9b0ca7c333a5b9cfc64c0e477f6891bea543d6623cc6a422ae65c207',
    ('double', 25, 0, 'random'): 'c552082926c3bb27f0fb350dac1f4779e00ec170e72d9b0e782f54b301e070f8',
    ('double', 25, 0, 'brake'): 'd5316f4b2110364ca2091e8aad8e8dae45c3251072926c5baf33bbd4416ecd0d',
    ('double', 25, 1, 'random'): '9916ea25a465c10f78b51e20291c17f075bf718e3f03322348a00044145c47b3',
    ('double', 25, 1, 'brake'): '1e54d5c3d4c5071ba5c6f4f52c56be483a9f9d1f772921a3c4f3530dc4cc9ddc',
    ('double', 25, 7, 'random'): '7980144bdefac4bac103c2e8563f214fd085963e37a4fd1d42c2f4ac8adb356d',
    ('double', 25, 7, 'brake'): '5670e8446604967a4fb188fdfe4d1789050723598ffc590aee0c063a80251696',
    ('mixed', 15, 0, 'random'): '194bf6c129d9c0af63d8bd50185fea105dde8bd35f92696e8f9eb3f4c41186ad',
    ('mixed', 15, 0, 'brake'): 'b915622d7199ddc5a12a59aad36da2e6047d440a975453e4071f51299ccbdd7e',
    ('mixed', 15, 1, 'random'): 'c297929b3b0661993acf9caf3720c9b3c1d7ab9de453771834830bfecffe8b31',
    ('mixed', 15, 1, 'brake'): '616855f575c4c1f0d6b6b5b7f779f4d4b39a42c32fff3f71e92776a966c7d0ff',
    ('mixed', 15, 7, 'random'): 'efbb8b45b0e4bbe85d705ef8eb7d0dca2499e595e4600c8c3a6d27ad294d4c0b',
    ('mixed', 15, 7, 'brake'): '82edc7cb2e8d0ec6b14b84ef5c9b8edaf1fee77ba3ea0ee197ac2ed06d5d7c2c',
    ('mixed', 20, 0, 'random'): '7a6dc9d1d50f14d216640a64a7fc5f5a3fef2a27072e8e756ffb391dc43d2f9a',
    ('mixed', 20, 0, 'brake'): 'db2d4419730ad69ef2c7f0e14c6d046dca094182604b27b26bc99139b290be76',
    ('mixed', 20, 1, 'random'): '0e83e3ee31d2cb0729e5671719f63fc27342f5e14f7cf2d773b868c2ac4a7d25',
    ('mixed', 20, 1, 'brake'): '6826623dc1c3815675fdbe902a224acfc758017d1bb1367db58a79f7293d0868',
    ('mixed', 20, 7, 'random'): 'c7bd1e4a517c5bf1581aac068f60a151d34cf3adb0ee08608c1f61776d530411',
    ('mixed', 20, 7, 'brake'): '3adac04e20030c95ef96df8b8fb8d80d37d01389eaecfbc8fcf3e1990da5ecae',
    ('mixed', 25, 0, 'random'): '12541d69e8540c20dd1ab0b056968f1fa265946f79cb2c88ed2182dfeaa1eb4b',
    ('mixed', 25, 0, 'brake'): 'c73988e87e801e456a54899874f6b303891dba308bf24a7545b0764333c148f8',
    ('mixed', 25, 1, 'random'): '085cd46486b61ee7cee8c4663ec159f7d3aa27465a136fecc17ce731d658d5ed',
    ('mixed', 25, 1, 'brake'): '149b90ff588c0128e74a97c89acebe8a43b64bd31d4009be54b82d1908de5864',
    ('mixed', 25, 7, 'random'): '9974edd4190265a0f3409cd2e9047342d65ba694db6e168ffb096835d1c90309',
    ('mixed', 25, 7, 'brake'): 'fb54e47240056da52c72d2f018fd23c8bdddbc5bc5bfd05ae30673b95ad6a4ae',
    ('cut_in', 15, 3, 'escape'): '17b362ab97417fa7da121253150e4a7964733b70d02d7fdf2aee6b68aa99fefb',
    ('cut_in', 20, 3, 'escape'): '4f2ef0ad5d23f81f47de8853e98c701713368555542717542b9ffe76ed3d298c',
    ('cut_in', 25, 3, 'escape'): '9fc7ed62ab09db01fbb45bd06e1e679050f64c86488963faa1fc34ac694ff7ed',
    ('mixed', 15, 3, 'escape'): '4f095f64c00dad76b88bef6a54ae182f83a18f8af04df023b5fdba7e7d380d64',
    ('mixed', 20, 3, 'escape'): 'ae95f0226d593b1a2125ab6d4aa25ccf02f73688cc9ac93979632a63995561b3',
    ('mixed', 25, 3, 'escape'): 'afe16c45c8da442db9527e77966375855c0b77f11eebc2cebd1ed0fb482ad55b',
    ('side_left', 15, 3, 'escape'): '9134297b98a3426b91f142131e4ff9eba26ed80a608f5e489939c2fc74c2d7f0',
    ('side_left', 20, 3, 'escape'): 'f87425d77adf2df50bca7a7c200e0a6bb3bfdad2deaa776d3bf297d5b47698d5',
    ('side_left', 25, 3, 'escape'): 'ce3db7d28a58b4aae698a29c43a069fb95a1ef0d6b9515a5450817ca79526f84',
    ('side_right', 15, 3, 'escape'): 'f2dce39ccb5e3e7be8af3df07c48418ae51798e12f6cc7cabd58501e49d88d96',
    ('side_right', 20, 3, 'escape'): '33482cd0416cadb510fa75e5de2703e703d66742c6c22198610a449bd962ed08',
    ('side_right', 25, 3, 'escape'): '58a2ae6e171419d1a24bf6c991e6a1287488a84da1355ee3fed754e1347e43eb',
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
