"""Domain leases and marks (crane_twin.study.domains): a domain chosen by hand is never leased beside it."""
from crane_twin.study.domains import lease_domain, share_domain


def test_a_marked_domain_is_not_leased_and_a_leased_one_not_marked(tmp_path):
    with share_domain(50, lock_dir=tmp_path) as marked:
        assert marked
        with share_domain(50, lock_dir=tmp_path) as again:
            assert again  # several runs may share a domain chosen by hand
            with lease_domain(base=50, lock_dir=tmp_path) as leased:
                assert leased == 51
    with lease_domain(base=50, lock_dir=tmp_path) as leased:
        assert leased == 50  # the marks are gone with their runs
        with share_domain(50, lock_dir=tmp_path) as marked:
            assert not marked  # leased (e.g. by a study for this very run): no mark, no error
