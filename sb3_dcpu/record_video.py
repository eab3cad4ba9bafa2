"""``python -m sb3_dcpu.record_video``: rl_zoo3's ``record_video`` with DCPU registered (all of rl_zoo3's arguments)."""

from sb3_dcpu.zoo import run_zoo_script


def main() -> None:
    run_zoo_script("record_video", inference=True)


if __name__ == "__main__":
    main()
