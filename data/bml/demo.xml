<?xml version="1.0" encoding="UTF-8"?>
<!-- The gestus demo: a greeting, a co-speech explanation with beats, deictics and iconics,
     then the same gestures played twice with opposite expressivity (calm, then vigorous)
     so that each quality shows: Spatial (size), Temporal (speed), Fluidity (holds and
     corners), Power (peak speed, overshoot), Tension (curved or straight paths),
     Repetition and Openness (elbow out). `gestus plot` draws it. -->
<bml xmlns="http://www.bml-initiative.org/bml/bml-1.0" id="intro" characterId="agent">
  <speech id="s1">
    <text><sync id="hello"/>Hello there! <sync id="me"/>I am gestus, and I move <sync id="you"/>for you.</text>
  </speech>
  <gesture id="wave" lexeme="WAVE" mode="RIGHT_HAND" start="s1:hello"/>
  <head id="nod1" lexeme="NOD" start="s1:hello+0.3" amount="0.8"/>
  <gesture id="self" lexeme="POINT_SELF" start="s1:me+0.4"/>
  <gesture id="offer" lexeme="POINT_YOU" start="s1:you"/>
</bml>
<bml xmlns="http://www.bml-initiative.org/bml/bml-1.0" id="explain" characterId="agent" composition="APPEND">
  <speech id="s2">
    <text><sync id="big"/>Some ideas are big, <sync id="small"/>others are small, <sync id="beat1"/>but every one <sync id="beat2"/>matters.</text>
  </speech>
  <gesture id="big" lexeme="BIG" start="s2:big">
    <description priority="1" type="gretabml">
      <SPC.value>0.8</SPC.value><PWR.value>0.6</PWR.value><FLD.value>0.5</FLD.value>
    </description>
  </gesture>
  <gesture id="small" lexeme="SMALL" start="s2:small">
    <description priority="1" type="gretabml">
      <SPC.value>-0.6</SPC.value><PWR.value>-0.5</PWR.value><TMP.value>-0.4</TMP.value>
    </description>
  </gesture>
  <gesture id="b1" lexeme="BEAT" mode="RIGHT_HAND" start="s2:beat1"/>
  <gesture id="b2" lexeme="BEAT" mode="RIGHT_HAND" start="s2:beat2">
    <description priority="1" type="gretabml">
      <PWR.value>0.9</PWR.value><TMP.value>0.5</TMP.value>
    </description>
  </gesture>
  <head id="shake" lexeme="SHAKE" start="s2:small" repetition="2"/>
  <head id="nod2" lexeme="NOD" stroke="b2:stroke" amount="1.0"/>
</bml>
<!-- Calm: small, slow, fluid (no holds), weak, loose, elbows in. -->
<bml xmlns="http://www.mindmakers.org/projects/BML" id="calm" characterId="agent" composition="APPEND">
  <gesture id="c1" lexeme="OFFER" start="0.2">
    <description priority="1" type="gretabml">
      <SPC.value>-0.5</SPC.value><TMP.value>-0.6</TMP.value><FLD.value>1</FLD.value>
      <PWR.value>-0.8</PWR.value><TEN.value>-0.8</TEN.value><OPN.value>-1</OPN.value>
    </description>
  </gesture>
  <gesture id="c2" lexeme="BALL" start="c1:strokeEnd">
    <description priority="1" type="gretabml">
      <SPC.value>-0.5</SPC.value><TMP.value>-0.6</TMP.value><FLD.value>1</FLD.value>
      <PWR.value>-0.8</PWR.value><TEN.value>-0.8</TEN.value><OPN.value>-1</OPN.value>
    </description>
  </gesture>
  <gesture id="c3" lexeme="BEAT" start="c2:end">
    <description priority="1" type="gretabml">
      <SPC.value>-0.5</SPC.value><TMP.value>-0.6</TMP.value><FLD.value>1</FLD.value>
      <PWR.value>-0.8</PWR.value><REP.value>0</REP.value>
    </description>
  </gesture>
  <torso id="c4" lexeme="BodyRecline" start="0.2"/>
</bml>
<!-- Vigorous: large, fast, jerky (holds, corners), powerful (overshoot), tense
     (straight), repeated, elbows out; the torso leans in. -->
<bml xmlns="http://www.mindmakers.org/projects/BML" id="vigorous" characterId="agent" composition="APPEND">
  <gesture id="v1" lexeme="OFFER" start="0.2">
    <description priority="1" type="gretabml">
      <SPC.value>0.8</SPC.value><TMP.value>0.8</TMP.value><FLD.value>-1</FLD.value>
      <PWR.value>1</PWR.value><TEN.value>1</TEN.value><OPN.value>1</OPN.value>
    </description>
  </gesture>
  <gesture id="v2" lexeme="BALL" start="v1:strokeEnd">
    <description priority="1" type="gretabml">
      <SPC.value>0.8</SPC.value><TMP.value>0.8</TMP.value><FLD.value>-1</FLD.value>
      <PWR.value>1</PWR.value><TEN.value>1</TEN.value><OPN.value>1</OPN.value>
    </description>
  </gesture>
  <gesture id="v3" lexeme="BEAT" start="v2:end">
    <description priority="1" type="gretabml">
      <SPC.value>0.8</SPC.value><TMP.value>0.8</TMP.value><FLD.value>-1</FLD.value>
      <PWR.value>1</PWR.value><REP.value>1</REP.value>
    </description>
  </gesture>
  <torso id="v4" lexeme="BodyLean" start="0.2"/>
</bml>
