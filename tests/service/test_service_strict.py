"""The strict body check validates each request body once (service.strict)."""

# no "from __future__ import annotations": FastAPI reads the local body type below

from typing import Annotated

from fastapi import Body, Depends, FastAPI
from fastapi.testclient import TestClient
from pydantic import BaseModel, model_validator

from service.errors import install
from service.strict import reuse_strict, strict_json

CALLS: list[int] = []


class Hold(BaseModel):
    """A model whose after-validator counts how often it runs."""

    mass: float
    count: int = 1

    @model_validator(mode="after")
    def _count(self) -> "Hold":
        CALLS.append(1)
        return self


def _app(reuse: bool) -> FastAPI:
    app = FastAPI()
    install(app)
    body_type = Annotated[Hold, reuse_strict(Hold), Body()] if reuse else Annotated[Hold, Body()]

    @app.post("/hold", dependencies=[Depends(strict_json(Hold))])
    async def hold(body: body_type) -> dict:  # type: ignore[valid-type]
        return {"mass": body.mass, "count": body.count}

    return app


def test_body_validated_once_and_strictly():
    with TestClient(_app(reuse=True)) as client, TestClient(_app(reuse=False)) as plain:
        CALLS.clear()
        r = client.post("/hold", json={"mass": 0.43, "count": 2})
        assert r.status_code == 200 and r.json() == {"mass": 0.43, "count": 2}
        assert len(CALLS) == 1  # the strict check's model, not a second validation
        CALLS.clear()
        assert plain.post("/hold", json={"mass": 0.43}).status_code == 200
        assert len(CALLS) == 2  # what FastAPI does on its own: strict check + lax validation
        r = client.post("/hold", json={"mass": "0.43"})  # lax mode would take the string
        assert r.status_code == 422 and r.json()["error"]["field"] == "mass"
        for _ in range(2):  # the reused model never leaks into the next request
            assert client.post("/hold", json={"mass": 1.0, "count": 3}).json()["count"] == 3
